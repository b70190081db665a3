"""POST /control: the call a robot's apex controller makes, answered from the policy or solved online.
Truth: the policy itself, and the step re-simulated with the reference path (rtol 1e-12)."""

import numpy as np
import pytest

from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.model.reference import step_reference

L = OrbitalLyapunov()
X, FP = [3.2, 1.35], [3.5, 1.3]


def _v_after(x, u, fp):
    status, v = step_reference(*x, *u, DEFAULT_PARAMS)
    assert status == 0
    return float(L.value(np.array([v["next_xdot"], v["next_y"]]), np.array(fp)))


def test_the_policys_control_and_what_it_does(client, trained):
    r = client.post("/control", json={"state": X, "fixed_point": FP})
    assert r.status_code == 200, r.text
    out = r.json()
    policy = client.app.state.context.policies.get(None)
    assert out["control"] == pytest.approx(list(policy(np.array(FP), np.array(X))[0]), abs=0)
    assert out["method"] == "policy" and out["policy_id"] == trained.policy_id and out["target"] is None
    assert out["v_now"] == pytest.approx(float(L.value(np.array(X), np.array(FP))), rel=1e-12)
    assert out["v_next"] == pytest.approx(_v_after(X, out["control"], FP), rel=1e-4)
    assert out["decay_met"] == (out["v_next"] <= 0.1 * out["v_now"] + 1e-15)


def test_online_meets_the_tight_decay_on_the_reference_path(client, trained):
    out = client.post("/control", json={"state": X, "fixed_point": FP, "method": "online"}).json()
    assert out["method"] == "online" and out["target"] == "tight" and out["decay_met"]
    assert _v_after(X, out["control"], FP) <= 0.01 * out["v_now"] * (1 + 1e-4)
    assert out["elapsed_ms"] > 0


def test_bad_control_requests(client, trained, make_client):
    for body, where in (({"state": [3.0, 0.9], "fixed_point": FP}, "state"), ({"state": X, "fixed_point": [9, 1.3]},
                        "fixed_point"), ({"state": X, "fixed_point": FP, "method": "pid"}, "method"),
                        ({"state": X}, "fixed_point")):
        r = client.post("/control", json=body)
        assert r.status_code == 422 and where in str(r.json()["detail"]), body
    empty = make_client(database_url=f"sqlite:///{client.app.state.settings.checkpoint_dir}/none.db")
    assert empty.post("/control", json={"state": X, "fixed_point": FP}).status_code == 503  # no policy yet


def test_the_schema_names_the_online_outcomes_and_one_vocabulary_for_the_laws(client):
    from workers.online import OnlineOutcome

    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    target = schemas["ControlAnswer"]["properties"]["target"]
    outcome = schemas[target["anyOf"][0]["$ref"].split("/")[-1]]
    assert outcome["enum"] == ["tight", "paper", "fallback", "fixed point"]
    assert all(o.message in target["description"] for o in OnlineOutcome)  # each outcome's meaning, stated
    # the laws by one name: /control's method is a funnels job's controller and an execution's, whose old name
    # for the policy's is said to be taken still
    method = schemas["ControlRequest"]["properties"]["method"]
    assert method["enum"] == ["policy", "online"]
    assert schemas["FunnelsJobRequest"]["properties"]["controller"]["enum"] == method["enum"]
    controller = schemas["ExecutionRequest"]["properties"]["controller"]
    assert {"policy", "online", "feedback"} <= set(controller["enum"]) and controller["default"] == "policy"
    assert "feedback: policy's old name, still accepted" in controller["description"]
