"""Verified funnels over REST: POST /jobs/funnels, GET /policies/{id}/funnels (and its figure), and plans
that compose them ("funnels": "verified")."""

import numpy as np

from workers.funnels import verify_funnel
from workers.model import OrbitalLyapunov

L = OrbitalLyapunov()


def _store_levels(store, policy_id, level: float):
    """Funnels of a real verification (fast path, 300 states) on a grid across the box, their level set to
    `level`: what the planner composes is what the store holds."""
    policy = lambda x_i, x_k: np.tile([0.3, 0.0, 0.0], (len(x_k), 1))
    for a in np.linspace(0, 7, 15):
        for b in np.linspace(1.05, 2.0, 7):
            r = verify_funnel(policy, (float(a), float(b)), n=300, method="fast").as_dict()
            store.funnels.upsert(policy_id=policy_id, job_id=None, result={**r, "c_star": level})


def test_a_funnels_job_is_queued_for_the_latest_policy(client, trained):
    r = client.post("/jobs/funnels", json={"n": 500, "fixed_points": [[2.0, 1.6]]})
    assert r.status_code == 202, r.text
    job = client.get(f"/jobs/{r.json()['job_id']}").json()
    assert job["kind"] == "funnels" and job["status"] == "queued" and job["n_total"] == 1
    assert job["parameters"]["policy_id"] == trained.policy_id and job["parameters"]["n"] == 500
    # every fixed point of the policy's table by default; bad requests say why
    assert client.post("/jobs/funnels", json={}).json()["n_total"] == 7
    assert client.post("/jobs/funnels", json={"n": 10}).status_code == 422
    assert client.post("/jobs/funnels", json={"policy_id": 99}).status_code == 404


def test_the_policys_funnels_their_figure_and_plans_that_compose_them(client, trained):
    pid = trained.policy_id
    empty = client.get(f"/policies/{pid}/funnels").json()
    assert empty["funnels"] == [] and "hopper validate --funnels" in empty["message"]
    assert client.get(f"/policies/{pid}/funnels.png").status_code == 404
    req = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "funnels": "verified"}
    refused = client.post("/plan", json=req)
    assert refused.status_code == 409 and "no verified funnels" in refused.json()["detail"]

    store = client.app.state.context.store
    _store_levels(store, pid, 0.3)
    report = client.get(f"/policies/{pid}/funnels").json()
    assert len(report["funnels"]) == 105 and report["verified"] == 105
    f = report["funnels"][0]
    assert f["c_star"] == 0.3 and f["n"] == 300 and f["method"] == "fast" and "failures" not in f
    png = client.get(f"/policies/{pid}/funnels.png")
    assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert client.get("/policies/99/funnels").status_code == 404

    plan = client.post("/plan", json=req).json()
    assert plan["found"] and plan["funnels"] == "verified"
    assert all(s["funnel_level"] == 0.3 for s in plan["steps"])
    assert all(L.at(s["state"], s["fixed_point"]) <= 0.3 + 1e-9 for s in plan["steps"][:-1])
    assumed = client.post("/plan", json={**req, "funnels": "assumed"}).json()
    assert assumed["funnels"] == "assumed" and all(s["funnel_level"] == 1.0 for s in assumed["steps"])
    assert plan["n_steps"] > assumed["n_steps"]  # smaller funnels: shorter steps, more of them
