"""GET/POST /robots and GET /robots/{name}, and the robot a listing or a request names (`robot`, `?robot=`)."""

import math

AUTH = {"Authorization": "Bearer tok"}


def test_robots_are_listed_added_and_shown(client):
    (paper,) = client.get("/robots").json()
    assert paper["name"] == "paper" and paper["params"]["k"] == 32000.0 and paper["y_range"] == [1.0, 2.0]
    r = client.post("/robots", json={"preset": "small"})
    assert r.status_code == 201, r.text
    small = r.json()
    assert small["params"]["m"] == 10.0 and small["params"]["l0"] == 0.5 and math.isclose(small["p_c_max"], 1250.0)
    assert [x["name"] for x in client.get("/robots").json()] == ["paper", "small"]
    shown = client.get("/robots/small").json()
    assert shown["id"] == small["id"] and shown["usage"] == {}
    r = client.post("/robots", json={"name": "heavy", "params": {"m": 120.0}})
    assert r.status_code == 201 and r.json()["params"]["m"] == 120.0 and r.json()["params"]["l0"] == 1.0


def test_a_taken_name_is_409_and_a_bad_robot_422_naming_its_field(client):
    assert client.post("/robots", json={"preset": "small"}).status_code == 201
    r = client.post("/robots", json={"preset": "small"})
    assert r.status_code == 409 and "exists already" in r.json()["detail"]
    r = client.post("/robots", json={"name": "low", "params": {"l0": 1.5}})  # the paper's box starts at 1 m
    assert r.status_code == 422 and r.json()["detail"].startswith("y_range: its lowest apex height 1 m is below")
    r = client.post("/robots", json={"name": "rev", "theta": [0.5, 0.1]})
    assert r.status_code == 422 and r.json()["detail"].startswith("theta: ")
    r = client.post("/robots", json={"name": "neg", "params": {"m": -1}})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "params", "m"]
    r = client.post("/robots", json={"name": "x", "wheels": 4})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "wheels"]
    assert [x["name"] for x in client.get("/robots").json()] == ["paper", "small"]  # nothing half-stored


def test_an_unknown_robot_is_404_wherever_it_is_named(client):
    assert client.get("/robots/ghost").status_code == 404
    for path in ("/jobs", "/policies", "/plans", "/executions", "/benchmarks", "/fixed-points"):
        r = client.get(path, params={"robot": "ghost"})
        assert r.status_code == 404 and "no robot named 'ghost'" in r.json()["detail"], (path, r.text)
    for path, body in (("/jobs/optimise", {"fixed_points": [[3, 1.5]], "grid": [2, 4]}), ("/jobs/train", {}),
                       ("/jobs/funnels", {}), ("/plan", {"start": [2, 1.3], "goal": [5, 1.3]}),
                       ("/benchmarks", {"seeds": 1})):
        r = client.post(path, json={**body, "robot": "ghost"})
        assert r.status_code == 404 and "no robot named 'ghost'" in r.json()["detail"], (path, r.text)
    assert client.get("/jobs", params={"robot": "Not A Name"}).status_code == 422


def test_adding_a_robot_needs_the_token_reading_them_does_not(make_client):
    c = make_client(api_token="tok")
    assert c.post("/robots", json={"preset": "small"}).status_code == 401
    assert c.get("/robots").status_code == 200 and c.get("/robots/paper").status_code == 200
    assert c.post("/robots", json={"preset": "small"}, headers=AUTH).status_code == 201


def test_a_plan_for_a_robot_checks_its_own_box(client):
    client.post("/robots", json={"preset": "small"})
    # (2, 1.3) is the paper's: on small (box y in [0.5, 1]) it lies outside; mapped, it is (sqrt(0.5) 2, 0.65)
    r = client.post("/plan", json={"robot": "small", "start": [2, 1.3], "goal": [3.5, 0.65]})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "start"]
    assert "outside the planning box" in r.json()["detail"][0]["msg"]
    client.post("/robots", json={"name": "tall", "params": {"l0": 1.2}, "y_range": [1.2, 2.4]})
    r = client.post("/plan", json={"robot": "tall", "start": [2, 1.2], "goal": [5, 1.5]})
    assert r.status_code == 422 and r.json()["detail"].startswith("start: apex height 1.2 m is not above the limit 1.2 m")


def test_a_robot_in_use_is_not_deleted_and_an_unused_one_is(client):
    from db.records import JobKind

    small = client.post("/robots", json={"preset": "small"}).json()
    client.post("/robots", json={"name": "typo", "params": {"m": 81.0}})
    client.app.state.context.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, robot_id=small["id"])
    r = client.delete("/robots/small")
    assert r.status_code == 409 and "used by 1 job" in r.json()["detail"] and "{'jobs': 1}" in r.json()["detail"]
    r = client.delete("/robots/paper")
    assert r.status_code == 409 and "default robot" in r.json()["detail"]
    assert client.delete("/robots/typo").json() == {"name": "typo", "deleted": True}
    assert client.delete("/robots/typo").status_code == 404
    assert [x["name"] for x in client.get("/robots").json()] == ["paper", "small"]
    assert client.get("/robots/small").json()["usage"] == {"jobs": 1}


def test_the_latest_policy_of_a_robot(client, trained):
    small = client.post("/robots", json={"preset": "small"}).json()
    assert client.get("/policies/latest", params={"robot": "paper"}).json()["id"] == trained.policy_id
    assert client.get("/policies/latest").json()["robot_id"] == 1
    r = client.get("/policies/latest", params={"robot": "small"})
    assert r.status_code == 404 and "for the robot 'small'" in r.json()["detail"]
    r = client.post("/plan", json={"robot": "small", "start": [1.5, 0.65], "goal": [3.5, 0.65]})
    assert r.status_code == 503 and "no policy has been trained yet for the robot 'small'" in r.json()["detail"]
    r = client.post("/plan", json={"robot": "small", "start": [1.5, 0.65], "goal": [3.5, 0.65],
                                   "policy_id": trained.policy_id})
    assert r.status_code == 409 and f"policy {trained.policy_id} belongs to the robot 'paper', not 'small'" in r.json()[
        "detail"]
    assert small["id"] == 2
