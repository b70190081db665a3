"""POST /plan's options that no other test reaches: policy_id (the plan is made with that policy's
controls, recomputed here from the stored checkpoint), max_step_v (every step lands inside it, by V
recomputed here), and the advice beside an sst plan of least energy (it was not made for pushes)."""

import numpy as np
import pytest

from service.usecases.plans import NOT_FOR_PUSHES
from tests.fitted import add_fitted, perturbed_checkpoint
from tests.helpers import store_paper_table
from workers.model import OrbitalLyapunov
from workers.policy import load_policy

L = OrbitalLyapunov()
REQ = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "seed": 0}


@pytest.fixture
def trained(client):
    """The client's store with the paper's table and the session's fitted policy: the policy's id."""
    store = client.app.state.context.store
    store_paper_table(store)
    return add_fitted(store)


def _tree_controls(store, policy_id, tree):
    """Each grown node's control as the stored policy gives it at its parent's state, towards its fixed point;
    and the control the plan recorded there."""
    policy = load_policy(store, policy_id)
    nodes = [n for n in tree if n["parent"] >= 0]
    recomputed = [policy(np.asarray(n["fixed_point"]), np.asarray(tree[n["parent"]]["state"]))[0] for n in nodes]
    return np.array(recomputed), np.array([n["control"] for n in nodes])


def test_a_plan_is_made_with_the_policy_named_and_the_latest_by_default(client, trained):
    store = client.app.state.context.store
    first = trained
    second = add_fitted(store, perturbed_checkpoint())  # its controls differ from the first's
    assert second != first
    small = {**REQ, "max_nodes": 20, "include_tree": True}
    for named in (first, second, None):
        plan = client.post("/plan", json={**small, "policy_id": named}).json()
        used = named if named is not None else second
        assert plan["policy_id"] == used and len(plan["tree"]) > 1, plan
        truth, planned = _tree_controls(store, used, plan["tree"])
        np.testing.assert_allclose(planned, truth, rtol=1e-5, atol=1e-6)
        other, _ = _tree_controls(store, first if used == second else second, plan["tree"])
        assert not np.allclose(planned, other, rtol=1e-3, atol=1e-3)
        assert store.plans.get(plan["id"]).policy_id == used  # logged with the policy that made it
    missing = client.post("/plan", json={**REQ, "policy_id": 999})
    assert missing.status_code == 404 and "999" in missing.json()["detail"]


def test_max_step_v_keeps_every_step_inside_it(client, trained):
    free = client.post("/plan", json={**REQ, "planner": "rrt-goal"}).json()
    assert free["found"]
    loose = max(L.at(s["next_state"], s["fixed_point"]) for s in free["steps"])
    bound = loose / 4  # tighter than the unbounded plan's largest step
    capped = client.post("/plan", json={**REQ, "planner": "rrt-goal", "max_step_v": bound}).json()
    assert capped["found"] and capped["request"]["max_step_v"] == bound
    assert all(L.at(s["next_state"], s["fixed_point"]) <= bound + 1e-12 for s in capped["steps"])
    assert capped["largest_step_v"] <= bound + 1e-12
    assert client.post("/plan", json={**REQ, "max_step_v": 0}).status_code == 422


def test_an_sst_plan_of_least_energy_says_it_was_not_made_for_pushes(client, trained):
    short = {"max_nodes": 300, "time_budget_ms": 3000}
    energy = client.post("/plan", json={**REQ, **short, "planner": "sst"}).json()
    explicit = client.post("/plan", json={**REQ, **short, "planner": "sst", "objective": "energy"}).json()
    for plan in (energy, explicit):
        assert plan["advice"] == NOT_FOR_PUSHES and '"margin": true' in plan["advice"]
        assert client.get(f"/plans/{plan['id']}").json()["advice"] == NOT_FOR_PUSHES  # read back, the same
    for made_for_execution in ({"planner": "sst", "margin": True}, {"planner": "sst", "objective": "steps"},
                               {"planner": "rrt-robust"}, {"planner": "rrt-goal"}):
        plan = client.post("/plan", json={**REQ, **short, **made_for_execution}).json()
        assert plan["advice"] is None, made_for_execution
        assert client.get(f"/plans/{plan['id']}").json()["advice"] is None
    # the margin's plan keeps what the advice promises: its nodes inside half their region
    margin = client.post("/plan", json={**REQ, **short, "planner": "sst", "margin": True}).json()
    assert margin["found"] and all(L.at(s["state"], s["fixed_point"]) <= 0.5 + 1e-9 for s in margin["steps"][:-1])


def test_each_planners_options_are_its_own_stated_in_the_document_and_old_bodies_still_read(client):
    from service.planning.planners import PLANNERS

    # the body is a union on `planner`: every registered planner is mapped to the request of its options
    doc = client.get("/openapi.json").json()
    body = doc["components"]["schemas"]["PlanRequest"]
    mapping = body["discriminator"]["mapping"]
    assert body["discriminator"]["propertyName"] == "planner" and set(mapping) == set(PLANNERS)
    assert mapping["sst"].endswith("/SSTPlanRequest") and mapping["rrt-robust"].endswith("/RRTPlanRequest")
    rrt = doc["components"]["schemas"]["RRTPlanRequest"]["properties"]
    assert rrt["objective"]["type"] == "null" and rrt["margin"]["const"] is False  # the schema says: none of sst's
    # bodies as clients sent them before the union (no policy is trained here: 503 is a body that was read)
    for old in ({}, {"planner": "rrt", "objective": None, "margin": False}, {"planner": "rrt-robust", "margin": False},
                {"planner": "sst", "objective": "steps", "margin": True}, {"planner": "sst", "objective": None}):
        r = client.post("/plan", json={**REQ, **old})
        assert r.status_code == 503, (old, r.text)
    # an option of another planner is a 422 naming its field (it was a 409)
    for wrong, field in (({"planner": "rrt-goal", "objective": "energy"}, "objective"),
                         ({"planner": "rrt-robust", "margin": True}, "margin"), ({"objective": "steps"}, "objective"),
                         ({"planner": "sst", "objective": "time"}, "objective"), ({"planner": ["sst"]}, "planner")):
        r = client.post("/plan", json={**REQ, **wrong})
        assert r.status_code == 422 and [e["loc"] for e in r.json()["detail"]] == [["body", field]], (wrong, r.text)


def test_an_execution_under_pushes_of_an_sst_plan_of_least_energy_carries_the_plans_advice(client, trained):
    short = {"max_nodes": 300, "time_budget_ms": 3000}
    energy = client.post("/plan", json={**REQ, **short, "planner": "sst"}).json()
    margin = client.post("/plan", json={**REQ, **short, "planner": "sst", "margin": True}).json()
    assert energy["found"] and margin["found"]
    run = {"trials": 1, "plant": "fast", "hold": 0}
    for plan, push_sigma, advice in ((energy, 0.1, NOT_FOR_PUSHES), (energy, 0.0, None), (margin, 0.1, None)):
        ex = client.post(f"/plans/{plan['id']}/executions", json={**run, "push_sigma": push_sigma}).json()
        assert ex["advice"] == advice, (plan["request"], push_sigma)
        assert client.get(f"/executions/{ex['id']}").json()["advice"] == advice  # read back, the same
    listed = client.get("/executions", params={"plan_id": energy["id"]}).json()["items"]
    assert sorted((e["parameters"]["push_sigma"], e["advice"]) for e in listed) == [(0.0, None), (0.1, NOT_FOR_PUSHES)]
