"""POST /plan on a terrain and the /terrains resource through the app (issue 32): the answer's steps carry apex,
foothold and next apex; every mistake is a 422 naming it with nothing stored; writing a terrain takes the token."""

import pytest

from service.usecases.plan_requests import TERRAIN_RULE

TOKEN = "s3cret"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def test_a_plan_on_a_terrain_and_back(client, trained):
    body = {"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": "stones", "goal_x": 4.0, "verify": True}
    r = client.post("/plan", json=body)
    assert r.status_code == 200, r.text
    plan = r.json()
    assert plan["found"] and plan["verification"]["verified"] and plan["terrain"] == "stones"
    step = plan["steps"][0]
    assert step["state"] == [0.0, 2.0, 1.3] and len(step["foothold"]) == 2 and len(step["next_state"]) == 3
    got = client.get(f"/plans/{plan['id']}").json()
    assert got["steps"] == plan["steps"] and got["terrain_id"] == plan["terrain_id"]
    # trial defect: the listing's row dropped the start's X and goal_x, which GET /plans/{id} has
    row = client.get("/plans").json()["items"][0]
    assert (row["start_x"], row["start"], row["goal_x"]) == (got["request"]["start"][0], [2.0, 1.3], got["goal_x"]) \
        == (0.0, [2.0, 1.3], 4.0)
    assert "(0, 2, 1.3) → (3, 1.3) beyond X = 4</td>" in client.get("/ui/plans").text  # the dashboard's listing
    t = client.get(f"/terrains/{plan['terrain_id']}").json()
    assert t["name"] == "stones" and t["usage"] == {"plans": 1} and t["gaps"] > 0
    assert [x["name"] for x in client.get("/terrains").json()["items"]] == ["flat", "stones"]
    # trial defect: the preset's segments sent inline were stored again as a new row; they are the preset's
    inline = client.post("/plan", json={**body, "terrain": {"segments": t["segments"]}, "verify": False}).json()
    assert inline["terrain_id"] == plan["terrain_id"] and client.get("/terrains").json()["total"] == 2
    fig = client.get(f"/plans/{plan['id']}/figure.png")
    assert fig.status_code == 200 and fig.content[:4] == b"\x89PNG"
    assert TERRAIN_RULE in str(client.get("/openapi.json").json()["paths"]["/plan"]["post"]["responses"]["422"])


@pytest.mark.parametrize("extra,phrase", [
    ({"terrain": {"segments": [[0, 2, 0], [1, 3, 0]]}}, "segments[1]: overlaps segments[0]"),
    ({"terrain": {"segments": [[0, 2, 0], [4, 3, 0]]}}, "segments[1]: is reversed"),
    ({"terrain": {"segments": [[1, 1, 0]]}}, "segments[0]: is empty"),
    ({"terrain": {"segments": [[0, 1, 0]] * 4097}}, "more than MAX_SEGMENTS"),
    ({"terrain": "stairs", "start": [0.0, 2.0, 0.9]}, "not above the leg length"),
    ({"terrain": "stairs", "goal_x": -3.0}, "goal_x: -3 m lies behind"),
    ({"terrain": "stairs", "goal_x": 100.0}, "goal_x: 100 m lies beyond the terrain's last ground, which ends at 25 m"),
    ({"terrain": {"segments": [[-2, 8, 0]]}, "goal_x": 8.5}, "beyond the terrain's last ground, which ends at 8 m"),
    ({"terrain": "stones", "start": [2.7, 2.0, 1.3]}, "lies over a gap"),
    ({"terrain": None, "goal_x": 2.0, "start": [2.0, 1.3]}, "goal_x: a goal position needs a terrain"),
])
def test_bad_terrain_requests_are_422_naming_it(client, extra, phrase):  # (no policy: refused before one is needed)
    body = {"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], **extra}
    r = client.post("/plan", json=body)
    assert r.status_code == 422 and phrase in str(r.json()["detail"]), r.text
    store = client.app.state.context.store
    assert store.plans.count() == 0 and store.terrains.count() == 1  # flat, the migration's: nothing stored


def test_non_finite_segments_are_422(client):
    r = client.post("/plan", content='{"start": [0, 2, 1.3], "goal": [3, 1.3], "terrain": {"segments": [[0, '
                    'Infinity, 0]]}}', headers={"content-type": "application/json"})
    assert r.status_code == 422 and "x_end is not finite" in str(r.json()["detail"])


def test_writing_a_terrain_takes_the_token(make_client):
    c = make_client(api_token=TOKEN)
    body = {"name": "two-steps", "segments": [[-2, 1, 0], [1, 2, 0.1], [2, 9, 0.2]]}
    assert c.post("/terrains", json=body).status_code == 401
    r = c.post("/terrains", json=body, headers=AUTH)
    assert r.status_code == 201 and r.json()["n_segments"] == 3 and r.json()["height_range"] == [0.0, 0.2]
    assert c.post("/terrains", json=body, headers=AUTH).status_code == 409
    bad = c.post("/terrains", json={"segments": [[0, 2, 0], [1, 3, 0]]}, headers=AUTH)
    assert bad.status_code == 422 and "overlaps" in bad.json()["detail"]
    assert c.get("/terrains/999").status_code == 404


def test_a_terrain_plan_executed_over_rest(client, trained):
    """POST /plans/{id}/executions on a plan made on stairs: on the stairs, the execution naming them; the trials'
    terrain fields in the answer and read back; a blind controller's trips counted by reason; nmpc and
    online-foothold refused for a flat plan."""
    plan = client.post("/plan", json={"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": "stairs",
                                      "goal_x": 5.0, "seed": 1}).json()
    assert plan["found"], plan
    r = client.post(f"/plans/{plan['id']}/executions", json={"trials": 2, "plant": "fast",
                                                              "controller": "online-foothold"})
    assert r.status_code == 201, r.text
    ex = r.json()
    assert ex["terrain_id"] == plan["terrain_id"] and ex["summary"]["success_rate"] == 1.0
    t = ex["trials"][0]
    assert t["start_x"] == 0.0 and t["end_x"] >= 5.0 and t["goal_x"] == 5.0 and t["failure"] is None
    assert t["records"][0]["apex"] == [0.0, 2.0, 1.3] and len(t["records"][0]["foothold"]) == 2
    assert client.get(f"/executions/{ex['id']}").json()["trials"] == ex["trials"]
    blind = client.post(f"/plans/{plan['id']}/executions", json={"trials": 3, "plant": "fast", "push_sigma": 0.3,
                                                                  "controller": "policy-blind"})
    assert blind.status_code == 201 and blind.json()["summary"]["failures"] == {"tripped": 3}
    assert {x["failure"] for x in blind.json()["trials"]} == {"tripped"}
    # the pages say a failure as people read it; the JSON keeps its key (above)
    page = client.get(f"/ui/executions/{blind.json()['id']}").text
    assert "tripped on a riser: 3" in page and "tripped on a riser: 3" in client.get("/ui/executions").text
    flat = client.post("/plan", json={"start": [2.0, 1.3], "goal": [3.0, 1.3], "seed": 1}).json()
    for name in ("nmpc", "online-foothold"):
        r = client.post(f"/plans/{flat['id']}/executions", json={"trials": 1, "controller": name})
        assert r.status_code == 422 and "sees the terrain" in r.text
    # the listings by terrain, by name or id; flat also lists what was made without one
    on_stairs = client.get("/plans", params={"terrain": "stairs"}).json()
    assert [p["id"] for p in on_stairs["items"]] == [plan["id"]] and on_stairs["total"] == 1
    assert client.get("/plans", params={"terrain": str(plan["terrain_id"])}).json()["items"] == on_stairs["items"]
    on_flat = client.get("/plans", params={"terrain": "flat"}).json()
    assert [p["id"] for p in on_flat["items"]] == [flat["id"]] and on_flat["total"] == 1
    runs = client.get("/executions", params={"terrain": "stairs"}).json()
    assert {e["id"] for e in runs["items"]} == {ex["id"], blind.json()["id"]} and runs["total"] == 2
    assert client.get("/executions", params={"terrain": "flat"}).json()["total"] == 0
    for ref, status, phrase in (("stones", 404, "no stored terrain named 'stones' (a preset is stored on its first use"),
                                ("999999", 404, "no terrain with id 999999"), ("a b", 422, "terrain")):
        for path in ("/plans", "/executions"):
            r = client.get(path, params={"terrain": ref})
            assert r.status_code == status and phrase in r.text, (path, ref, r.text)


def test_the_plan_page_of_a_terrain_plan_shows_its_figure(client, trained):
    plan = client.post("/plan", json={"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": "stairs",
                                      "goal_x": 5.0, "seed": 1}).json()
    page = client.get("/ui/plan", params={"plan_id": plan["id"]})
    assert page.status_code == 200, page.text
    src = f'/plans/{plan["id"]}/figure.png'
    assert f'<img src="{src}"' in page.text and 'on stairs' in page.text
    fig = client.get(src)
    assert fig.status_code == 200 and fig.headers["content-type"] == "image/png" and fig.content[:4] == b"\x89PNG"


@pytest.mark.parametrize("generate,phrase", [
    ({"kind": "rough", "options": {"length": 1e9}}, "generate.options.length: must lie in (-2, 1000]"),
    ({"kind": "rough", "options": {"segment": 1e-9}}, "generate.options.segment: must lie in [0.05, 10]"),
    ({"kind": "stairs", "options": {"tread": 0.1, "length": 500}}, "would have 4982 segments"),
    # trial defect (issue 32): a 10 m rise was generated and stored; each option's range is what a 1 m leg meets
    ({"kind": "stairs", "options": {"step_height": 10}}, "generate.options.step_height: must lie in (0, 0.5] (m), "
                                                          "got 10 (a rise over L0/2 is a wall to a leg of L0 = 1 m"),
    ({"kind": "stones", "options": {"gap": 5.0}}, "generate.options.gap: must lie in [0.05, 3] (m), got 5.0 (narrower"),
    ({"kind": "mix", "options": {"sigma": 1}}, "generate.options.sigma: must lie in [0, 0.2] (m), got 1 (beyond 0.2 L0"),
    ({"kind": "stairs", "options": {"step_height": True}}, "step_height: must be a number, got True"),
    ({"kind": "stairs", "options": {"step_height": "0.1"}}, "step_height: must be a number, got '0.1'"),
    # trial defect: flat was generated, a new copy of flat ground per request with its unused seed recorded
    ({"kind": "flat"}, "generate.kind: 'flat' is a preset, not a kind of course: plan on it by its name"),
    ({"kind": "flat", "seed": 5, "options": {"length": 5}}, "'flat' is a preset, not a kind of course"),
    ({"kind": "stairs-up"}, "'stairs-up' is a preset, not a kind of course"),
    ({"kind": "ramp"}, "generate.kind: must be one of 'stairs', 'stones', 'rough', 'mix', got 'ramp'"),
    ({"kind": "stairs", "options": {"bogus": 1}}, "its options: step_height, tread, direction, max_flight"),
])
def test_generator_options_are_422_naming_them_with_nothing_stored(client, generate, phrase):
    r = client.post("/terrains", json={"generate": generate})
    assert r.status_code == 422 and phrase in r.json()["detail"], r.text
    assert client.app.state.context.store.terrains.count() == 1  # flat only


@pytest.mark.parametrize("segments,phrase", [([[0, 1, 1e308]], "height = 1e+308 m lies beyond ±1000 m"),
                                             ([[0, 1e300, 0]], "x_end = 1e+300 m lies beyond ±1e+06 m"),
                                             ([["0", "2", "0"]], "x_start must be a number, got '0'")])
def test_segments_beyond_the_bounds_are_422(client, segments, phrase):
    r = client.post("/terrains", json={"segments": segments})
    assert r.status_code == 422 and phrase in r.json()["detail"], r.text
    assert client.app.state.context.store.terrains.count() == 1


def test_a_terrain_by_name_and_deleted_unless_something_ran_on_it(make_client):
    c = make_client(api_token=TOKEN)
    t = c.post("/terrains", json={"name": "two-steps", "segments": [[-2, 1, 0], [1, 9, 0.1]]}, headers=AUTH).json()
    assert c.get("/terrains/two-steps").json()["id"] == t["id"] == c.get(f"/terrains/{t['id']}").json()["id"]
    missing = c.get("/terrains/stepgap")
    assert missing.status_code == 404 and "no stored terrain named 'stepgap'" in missing.json()["detail"]
    store = c.app.state.context.store
    pid = store.plans.add(request={"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": t["id"]},
                          result={"found": True, "status": "found", "n_steps": 1}, policy_id=None, terrain_id=t["id"])
    eid = store.executions.add(plan_id=pid, policy_id=None, controller="policy", n_trials=1, success_rate=1.0,
                               parameters={}, summary={}, trials=[])
    assert c.delete(f"/terrains/{t['id']}").status_code == 401
    used = c.delete(f"/terrains/{t['id']}", headers=AUTH)
    assert used.status_code == 409, used.text
    assert f"is used by 1 plans ({pid}); 1 executions ({eid}): it is kept" in used.json()["detail"]
    assert c.delete("/terrains/1", headers=AUTH).status_code == 409  # flat: never
    free = c.post("/terrains", json={"segments": [[-2, 3, 0]]}, headers=AUTH).json()
    gone = c.delete(f"/terrains/{free['id']}", headers=AUTH)
    assert gone.status_code == 200 and gone.json() == {"id": free["id"], "name": None, "deleted": True}
    assert c.get(f"/terrains/{free['id']}").status_code == 404 and c.get("/terrains/two-steps").status_code == 200
    assert c.delete("/terrains/999", headers=AUTH).status_code == 404
    # by name, as by id: the same answers
    assert c.delete("/terrains/two-steps", headers=AUTH).status_code == 409
    assert c.delete("/terrains/flat", headers=AUTH).status_code == 409
    assert c.delete("/terrains/stepgap", headers=AUTH).status_code == 404
    # a name no terrain can have (what a link from an unnamed terrain's null name gives): not found, not a 422
    for path in ("/terrains/None", "/terrains/Two-Steps"):
        assert c.get(path).status_code == 404 and c.delete(path, headers=AUTH).status_code == 404, path
    assert c.get("/terrains/12345678901").status_code == 422  # digits only and no id (over 10 digits)
    assert "no stored terrain named 'None'" in c.get("/terrains/None").json()["detail"]
    named = c.post("/terrains", json={"name": "spare", "segments": [[-2, 3, 0]]}, headers=AUTH).json()
    assert c.delete("/terrains/spare", headers=AUTH).json() == {"id": named["id"], "name": "spare", "deleted": True}


def test_the_presets_are_listed_with_their_parameters_and_presets_is_no_terrains_name(make_client):
    # trial defect: no listing of the presets; GET /terrains/presets was a 404 for a terrain named "presets"
    c = make_client(api_token=TOKEN)
    r = c.get("/terrains/presets")
    assert r.status_code == 200, r.text
    presets = {p["name"]: p for p in r.json()}
    assert list(presets) == ["flat", "stairs-up", "stairs-down", "stairs", "stones", "rough", "mix"]
    up = presets["stairs-up"]
    assert up["kind"] == "stairs" and up["parameters"] == {"step_height": 0.1, "tread": 0.5, "direction": "up",
                                                           "max_flight": 5, "seed": 0, "length": 20.0, "run_up": 2.0}
    assert up["description"] == "stairs up: rise 0.1 m, tread 0.5 m, seed 0" and up["n_segments"] == 38
    assert presets["flat"]["parameters"] == {} and presets["stones"]["gaps"] > 0
    # what a plan on one stores is that ground (the generator's kind and parameters give it again)
    gen = c.post("/terrains", json={"generate": {"kind": "stairs", "options": {"direction": "up"}}}, headers=AUTH)
    assert gen.status_code == 201 and gen.json()["n_segments"] == 38
    taken = c.post("/terrains", json={"name": "presets", "segments": [[-2, 3, 0]]}, headers=AUTH)
    assert taken.status_code == 422 and "names the list of presets" in taken.json()["detail"]
    assert c.app.state.context.store.terrains.get("presets") is None


def test_the_presets_path_answers_get_alone(make_client):
    # DELETE /terrains/presets was a delete by name, and Allow named it: the by-name routes now leave that path alone
    c = make_client(api_token=TOKEN)
    r = c.delete("/terrains/presets", headers=AUTH)
    assert r.status_code == 405 and r.headers["allow"] == "GET"
    assert c.get("/terrains/presetsx").status_code == 404 and c.get("/terrains/flat").json()["id"] == 1


@pytest.mark.parametrize("terrain", [{"segments": [[0, 1, 0]] * 4097}, [[0, 1, 0]] * 4097])
def test_a_422_for_too_many_segments_names_the_bound_and_the_count_without_echoing_them(client, terrain):
    # trial defect: the 422 echoed all 4,097 segments (33 kB) back as pydantic's "input"
    r = client.post("/plan", json={"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": terrain})
    assert r.status_code == 422 and len(r.content) < 1000, r.text[:300]
    (error,) = r.json()["detail"]
    assert error["loc"] == ["body", "terrain"] and "input" not in error
    if isinstance(terrain, dict):
        assert "has 4097 segments, more than MAX_SEGMENTS = 4096" in error["msg"]
    else:  # not {"segments": [...]}: named as such, the value cut short
        assert "must be a terrain's id, a name or" in error["msg"] and "...]" in error["msg"]
    short = client.post("/plan", json={"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": {"segments": 3}})
    assert short.status_code == 422 and short.json()["detail"][0]["input"] == {"segments": 3}  # a short one is echoed
