"""POST /plan and the plan log, against SQLite and Postgres."""


import pytest

from service.planning.termination import ITERATIONS_PER_NODE
from service.usecases.plan_requests import MAX_TIME_BUDGET_MS
from tests.service.api.conftest import PLAN_CONFIG
from workers.train import train_policy


def test_no_policy_is_503(client):
    r = client.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3]})
    assert r.status_code == 503
    assert "no policy has been trained yet" in r.json()["detail"]


@pytest.mark.parametrize("body,loc,message", [
    ({"start": [2, 1.3], "goal": [9, 1.3]}, ["body", "goal"], "lies outside the planning box"),
    ({"start": [2, 0.9], "goal": [5, 1.3]}, ["body", "start"], "lies outside the planning box"),
    ({"start": [2, 1.0], "goal": [5, 1.3]}, ["body", "start"], "is not above the limit 1 m (the leg length l0)"),
    ({"start": [2, 1.3], "goal": [5, 1.3], "max_nodes": 0}, ["body", "max_nodes"], "greater than or equal to 1"),
    ({"start": [2, 1.3], "goal": [5, 1.3], "max_nodes": 10001}, ["body", "max_nodes"], "less than or equal to 10000"),
    ({"start": [2, 1.3], "goal": [5, 1.3], "colour": "red"}, ["body", "colour"], "Extra inputs are not permitted"),
    ({"start": [2, 1.3], "goal": [5, 1.3], "planner": "a*"}, ["body", "planner"], "'rrt-robust' or 'sst'"),
    ({"start": [2], "goal": [5, 1.3]}, ["body", "start"], "Field required"),
])
def test_bad_requests_are_422_with_field_messages(client, body, loc, message):
    r = client.post("/plan", json=body)
    assert r.status_code == 422
    errors = r.json()["detail"]
    assert any(e["loc"][:len(loc)] == loc and message in e["msg"] for e in errors), errors


def test_non_finite_numbers_are_422(client):
    r = client.post("/plan", content='{"start": [NaN, 1.3], "goal": [5, Infinity]}',
                    headers={"content-type": "application/json"})
    assert r.status_code == 422
    locs = {tuple(e["loc"][:2]) for e in r.json()["detail"]}
    assert ("body", "start") in locs and ("body", "goal") in locs
    assert all("finite" in e["msg"] for e in r.json()["detail"])


def test_plan_found_logged_and_drawn(client, trained):
    r = client.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 3, "include_tree": True,
                                   "verify": True})
    assert r.status_code == 200, r.text
    p = r.json()
    assert p["found"] and p["status"] == "found" and p["policy_id"] == trained.policy_id
    assert p["n_steps"] == len(p["steps"]) >= 3 and p["tree_size"] == len(p["tree"])
    assert p["verification"]["verified"] and p["verification"]["max_deviation"] < 1e-5
    # the steps chain: each starts where the last ended, and the last reaches the goal
    assert p["steps"][0]["state"] == [2.0, 1.3]
    for a, b in zip(p["steps"], p["steps"][1:]):
        assert a["next_state"] == b["state"]
    assert p["steps"][-1]["v_goal"] <= 0.1
    got = client.get(f"/plans/{p['id']}").json()
    assert got["steps"] == p["steps"] and got["id"] == p["id"] and got["tree"] is None
    assert client.get(f"/plans/{p['id']}", params={"include_tree": True}).json()["tree"] == p["tree"]
    png = client.get(f"/plans/{p['id']}/figure.png")
    assert png.status_code == 200 and png.headers["content-type"] == "image/png"
    assert png.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert client.get("/plans/9999").status_code == 404


def test_not_found_is_200_with_status(client, trained):
    r = client.post("/plan", json={"start": [2, 1.3], "goal": [6.5, 1.9], "max_nodes": 1, "planner": "rrt"})
    assert r.status_code == 200
    p = r.json()
    assert p["found"] is False and p["status"] == "no_path" and p["closest"]["v_goal"] > 0.1


def test_a_newer_policy_is_picked_up_without_restart(client, trained, tmp_path):
    first = client.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3]}).json()["policy_id"]
    newer = train_policy(client.app.state.context.store, config=PLAN_CONFIG, checkpoint_dir=tmp_path / "ck").policy_id
    assert newer != first
    assert client.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3]}).json()["policy_id"] == newer
    assert client.get("/policies/latest").json()["id"] == newer
    page = client.get("/policies").json()
    assert [p["id"] for p in page["items"]] == [newer, first] and page["total"] == 2
    assert client.get("/policies", params={"limit": 1, "offset": 1}).json()["items"][0]["id"] == first


def test_executions_over_rest(client, trained):
    p = client.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 1, "planner": "rrt-robust"}).json()
    r = client.post(f"/plans/{p['id']}/executions", json={"trials": 3, "push_sigma": 0.1, "plant": "fast"})
    assert r.status_code == 201, r.text
    ex = r.json()
    assert ex["summary"]["trials"] == 3 and len(ex["trials"]) == 3 and ex["trials"][0]["records"]
    assert client.get(f"/executions/{ex['id']}").json()["summary"] == ex["summary"]
    assert client.get(f"/executions/{ex['id']}", params={"include_trials": False}).json()["trials"] is None
    png = client.get(f"/executions/{ex['id']}/figure.png")
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
    gif = client.get(f"/executions/{ex['id']}/animation.gif", params={"trial": 2})
    assert gif.status_code == 200 and gif.headers["content-type"] == "image/gif"
    assert client.get(f"/executions/{ex['id']}/animation.gif", params={"trial": 3}).status_code == 404
    page = client.get("/executions", params={"plan_id": p["id"]}).json()
    assert page["items"][0]["id"] == ex["id"] and page["total"] == 1
    assert client.post("/plans/999/executions", json={}).status_code == 404
    assert client.post(f"/plans/{p['id']}/executions", json={"trials": 0}).status_code == 422


def test_a_long_execution_over_rest_is_accepted_as_a_job(make_client, trained):
    client = make_client(sync_execution_steps=10)
    p = client.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 1, "planner": "rrt-robust"}).json()
    short = client.post(f"/plans/{p['id']}/executions", json={"trials": 1, "hold": 0, "plant": "fast"})
    assert short.status_code == 201 and short.json()["summary"]["trials"] == 1  # at most 10 steps: answered
    r = client.post(f"/plans/{p['id']}/executions", json={"trials": 4, "plant": "fast"})
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["kind"] == "execute" and job["status"] == "queued" and job["n_total"] == 4
    assert r.headers["location"] == f"/jobs/{job['id']}"
    assert client.get(r.headers["location"]).json()["parameters"]["plan_id"] == p["id"]
    assert client.get("/jobs", params={"kind": "execute"}).json()["total"] == 1
    assert client.post(f"/jobs/{job['id']}/cancel").json()["status"] == "cancelled"


def test_an_optimal_plan_over_rest_says_what_it_cost_and_when(client, trained, monkeypatch):
    # Ended by its node cap, not the clock: 100 nodes (about 0.2 s here) under the largest time budget, so a
    # loaded machine plans the same tree. Seed 1 improves on its first plan twice (steps 7, 5, 4). That a time
    # budget ends an anytime run with its best plan is test_planner.py's (a clock that ticks per reading).
    body = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "planner": "sst", "objective": "steps", "seed": 1,
            "max_nodes": 100, "time_budget_ms": MAX_TIME_BUDGET_MS, "max_step_v": 50.0, "clearance": 0.1}
    r = client.post("/plan", json=body)
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["found"] and plan["planner"] == "sst" and plan["objective"] == "steps"
    history = plan["cost_history"]
    assert history and plan["first_cost"] == history[0]["cost"] >= history[-1]["cost"] == plan["n_steps"]
    assert plan["energy_j"] == pytest.approx(sum(s["energy_j"] for s in plan["steps"]), rel=1e-12)
    # anytime: the node cap ended it (not the iteration cap, not the clock), after plans better than its first,
    # and it answered with the best plan so far
    assert plan["tree_size"] == body["max_nodes"] + 1 and plan["iterations"] < ITERATIONS_PER_NODE * body["max_nodes"]
    assert len(history) > 1 and history[-1]["cost"] == min(h["cost"] for h in history) < plan["first_cost"]
    assert client.get(f"/plans/{plan['id']}").json()["cost_history"] == history  # logged as answered
    # executed through the same routes; replans are made the way the plan was (sst, its objective)
    from service.usecases import executions

    made_with = []

    def make_controller(name, policy, goal, *, planner_config=None, **robot):
        made_with.append(planner_config)
        return real_make_controller(name, policy, goal, planner_config=planner_config, **robot)

    real_make_controller = executions.make_controller
    monkeypatch.setattr(executions, "make_controller", make_controller)
    ex = client.post(f"/plans/{plan['id']}/executions", json={"controller": "replan", "trials": 2, "push_sigma": 0.1,
                                                              "plant": "fast"})
    assert ex.status_code == 201, ex.text
    assert ex.json()["summary"]["trials"] == 2
    # the replanner's configuration is the stored request's (PlanRequest fields -> PlannerConfig)
    (config,) = made_with
    assert (config.planner, config.options.objective, config.max_step_v, config.clearance, config.options.margin) == \
        ("sst", "steps", 50.0, 0.1, False)
    body_margin = {**body, "objective": "energy", "margin": True, "max_step_v": None, "clearance": None}
    with_margin = client.post("/plan", json=body_margin).json()
    assert with_margin["found"], with_margin["status"]
    assert client.post(f"/plans/{with_margin['id']}/executions", json={"controller": "replan", "trials": 1,
                                                                      "plant": "fast"}).status_code == 201
    assert (made_with[1].options.objective, made_with[1].max_step_v, made_with[1].clearance,
            made_with[1].options.margin) == \
        ("energy", None, None, True)
    # objective and margin belong to sst (a 422 the schema states: rrt-goal's request takes neither); an rrt plan
    # reports its energy too
    wrong = client.post("/plan", json={**body, "planner": "rrt-goal"})
    assert wrong.status_code == 422 and {e["loc"][1] for e in wrong.json()["detail"]} == {"objective"}
    assert "an option of the sst planner" in wrong.json()["detail"][0]["msg"]
    rrt = client.post("/plan", json={"start": [2.0, 1.3], "goal": [5.0, 1.3]}).json()
    assert rrt["energy_j"] > 0 and rrt["cost_history"] is None and all(s["mcot"] > 0 for s in rrt["steps"])


def test_the_plan_log_lists_each_plans_start_and_goal_as_requested(client):
    store = client.app.state.context.store
    asked = {store.plans.add(request={"start": [2.0, 1.3], "goal": [5.0, 1.4], "planner": "rrt-goal"},
                             result={"found": True, "status": "found", "n_steps": 3}, policy_id=None):
             ((2.0, 1.3), (5.0, 1.4)),
             store.plans.add(request={"start": [3.5, 1.2], "goal": [0.5, 1.6], "planner": "sst"},
                             result={"found": False, "status": "no_path"}, policy_id=None):
             ((3.5, 1.2), (0.5, 1.6))}
    stored = {p.id: (p.start, p.goal) for p in store.plans.list()}
    assert stored == asked, f"the store lists (start, goal) {stored}, not the requested {asked}"  # x != y everywhere
    listed = {p["id"]: (tuple(p["start"]), tuple(p["goal"])) for p in client.get("/plans").json()["items"]}
    assert listed == asked, f"GET /plans lists (start, goal) {listed}, not the requested {asked}"
