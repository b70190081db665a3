"""Funnels jobs run by the API's job runner on the session's Ray cluster: one cancelled mid-job, one on a
policy deleted under it, one with the online controller (POST /jobs/funnels, "controller": "online");
and a plan composed of the c* such a job computed ("funnels": "verified" on a real c*, not one set by
the test).

Small jobs: two of the paper's fixed points, 300 states each (the fewest a funnel takes). The jobs the
REST API queues verify on the default path (hybrid: the fast path, the reference path where it decides, so every
outcome is the reference path's); the cancel and deleted-policy tests, where the result does not matter, queue
theirs in the store on the fast path (workers.funnels.submit_funnels_job)."""

import numpy as np
import pytest

from service.planning.goal import GOAL_V
from tests.fitted import add_fitted, fitted_policy
from tests.helpers import ChunkHold, store_paper_table, wait_until
from workers.control_laws import OnlineLaw
from workers.funnels import submit_funnels_job, verify_funnel
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.model.reference import step_reference

L = OrbitalLyapunov()
A, B = (2.0, 1.3), (3.0, 1.5)  # two of the paper's fixed points
FINISHED = ("completed", "failed", "cancelled")
#: For the two tests whose jobs take seconds of reference-path steps: what a job computes does not
#: depend on the store, so one of them is enough (the cancel and deleted-policy tests run on both).
ONE_STORE = pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)


def _job(client, job_id, until=FINISHED, timeout=600.0) -> dict:
    """The job once its status is one of `until` (a deadline against a hang, not a speed)."""
    def seen():
        j = client.get(f"/jobs/{job_id}").json()
        return j if j["status"] in until else None

    return wait_until(seen, f"job {job_id} reaching {until}", timeout=timeout)


def _points(client, pid, controller="policy") -> list[tuple[float, float]]:
    report = client.get(f"/policies/{pid}/funnels", params={"controller": controller}).json()
    return [(f["fixed_xdot"], f["fixed_y"]) for f in report["funnels"]]


def _fast_job(store, pid, points) -> int:
    """A funnels job queued in the store: 300 states per point on the fast path (a fraction of a second)."""
    return submit_funnels_job(store, pid, fixed_points=points, n=300, method="fast")


def _delete_policy(store, policy_id: int) -> None:
    """What an operator's SQL does (no route deletes a policy): the row goes, its funnels with it."""
    from sqlalchemy import delete

    from db.models import Policy

    store.tx.run(lambda s: s.execute(delete(Policy).where(Policy.id == policy_id)))


@pytest.fixture
def runner_client(make_client, ray_cluster):
    """An API whose job runner runs the jobs, its store holding the paper's table and the fitted policy."""
    client = make_client(run_jobs=True, job_poll_seconds=0.2)
    store_paper_table(client.app.state.context.store)
    return client, add_fitted(client.app.state.context.store)


@pytest.mark.slow
def test_a_funnels_job_cancelled_mid_job_stops_keeps_its_funnels_and_resume_finishes_it(runner_client):
    c, pid = runner_client
    store, runner = c.app.state.context.store, c.app.state.runner
    with ChunkHold(B):  # B's task waits: the job cannot complete before the test has cancelled it
        job_id = _fast_job(store, pid, [A, B])
        wait_until(lambda: c.get(f"/jobs/{job_id}").json()["n_done"] >= 1, "the funnel of A stored")
        r = c.post(f"/jobs/{job_id}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelled"
        # its driver stops (the runner lets go of its task: nothing writes funnels after that)
        wait_until(lambda: job_id not in runner._refs, "the runner letting go of the cancelled job", timeout=60)
        assert _points(c, pid) == [A]
    j = c.get(f"/jobs/{job_id}").json()
    assert j["status"] == "cancelled" and j["n_done"] == 1 and j["result"] is None
    first = c.get(f"/policies/{pid}/funnels").json()["funnels"][0]

    r = c.post(f"/jobs/{job_id}/resume")
    assert r.status_code == 202 and r.json()["status"] == "queued"
    j = _job(c, job_id)
    assert j["status"] == "completed" and j["n_done"] == j["n_total"] == 2, j["error"]
    rows = c.get(f"/policies/{pid}/funnels").json()["funnels"]
    assert [(f["fixed_xdot"], f["fixed_y"]) for f in rows] == [A, B]
    assert rows[0] == first  # A's funnel kept as it was, not computed again


@pytest.mark.slow
def test_a_funnels_job_on_a_deleted_policy_fails_saying_so_and_loses_nothing_else(make_client, ray_cluster):
    idle = make_client()  # no runner yet: a job queued now stays queued
    store = idle.app.state.context.store
    store_paper_table(store)
    keep, doomed = add_fitted(store), add_fitted(store)
    # another policy's funnel, which no failure below may touch
    store.funnels.upsert(policy_id=keep, job_id=None,
                         result=verify_funnel(fitted_policy(), A, n=300, method="fast").as_dict())
    before = idle.get(f"/policies/{keep}/funnels").json()

    # deleted while its job was queued: refused when it starts, by name, and not resumed
    queued = _fast_job(store, doomed, [B])
    _delete_policy(store, doomed)
    c = make_client(run_jobs=True, job_poll_seconds=0.2)
    j = _job(c, queued)
    assert j["status"] == "failed" and f"policy {doomed} does not exist" in j["error"], j
    r = c.post(f"/jobs/{queued}/resume")
    assert r.status_code == 409 and f"policy {doomed}, which no longer exists" in r.json()["detail"], r.text

    # deleted while its job ran: its task held until the policy is gone, then its result refused by name
    doomed = add_fitted(store)
    with ChunkHold(B) as hold:
        running = _fast_job(store, doomed, [B])
        hold.wait_entered()  # its driver has read the policy and its task is under way
        _delete_policy(store, doomed)
    j = _job(c, running)
    assert j["status"] == "failed" and j["error"].startswith(f"policy {doomed} was deleted while the job ran"), j
    assert j["parameters"]["policy_id"] == doomed and j["parameters"]["fixed_points"] == [list(B)]

    # nothing else lost: the other policy's funnels as they were, and the runner goes on with the next job
    assert c.get(f"/policies/{keep}/funnels").json() == before
    assert _job(c, _fast_job(store, keep, [B]))["status"] == "completed"
    assert _points(c, keep) == [A, B]


@pytest.mark.slow
@ONE_STORE
def test_a_funnels_job_with_the_online_controller_stores_the_online_solves_funnel(runner_client):
    c, pid = runner_client
    r = c.post("/jobs/funnels", json={"policy_id": pid, "controller": "online", "fixed_points": [A], "n": 300,
                                      "c": 0.5})
    assert r.status_code == 202, r.text
    j = _job(c, r.json()["job_id"])
    assert j["status"] == "completed" and j["parameters"]["controller"] == "online", j["error"]
    (f,) = c.get(f"/policies/{pid}/funnels", params={"controller": "online"}).json()["funnels"]
    assert f["controller"] == "online" and (f["fixed_xdot"], f["fixed_y"]) == A and f["c"] == 0.5
    assert f["method"] == "hybrid" and f["n"] == 300
    # what the online solve verifies there directly: the same seeded states, solves and steps (the
    # policy itself, at these states, meets the condition on fewer: a job that used it would differ)
    direct = verify_funnel(OnlineLaw(fitted_policy()).batch, A, name="online", c=0.5, n=300)
    assert ((f["c_star"], f["n_within"], f["n_met_within"], f["share_met"])
            == (direct.c_star, direct.n_within, direct.n_met_within, direct.share_met))
    assert f["c_star"] > 0
    # the policy's own funnels are another controller's: none stored, and a verified plan refused for want of them
    assert c.get(f"/policies/{pid}/funnels").json()["funnels"] == []
    r = c.post("/plan", json={"start": list(A), "goal": list(B), "funnels": "verified", "policy_id": pid})
    assert r.status_code == 409 and "no verified funnels" in r.json()["detail"]


def _level(rows, fixed_point) -> float:
    """The planner's rule, restated from the stored rows: the smallest c* of the verified points within
    one ellipse unit of `fixed_point` (0 when none is)."""
    near = [r["c_star"] for r in rows
            if ((fixed_point[0] - r["fixed_xdot"]) / L.s1) ** 2 + ((fixed_point[1] - r["fixed_y"]) / L.s2) ** 2 <= 1]
    return min(near, default=0.0)


@pytest.mark.slow
@ONE_STORE
def test_a_plan_on_the_c_star_a_funnels_job_computed_stays_in_those_funnels(runner_client):
    c, pid = runner_client
    # sampled in V <= 0.1: the fitted policy misses Eq. 7's decay just above the floor V = 0.1 (its
    # failing states start at V = 0.101-0.105 on all seven of the paper's points), so a c* above 0 lies there
    r = c.post("/jobs/funnels", json={"policy_id": pid, "fixed_points": [A, B], "n": 300, "c": 0.1})
    assert r.status_code == 202, r.text
    j = _job(c, r.json()["job_id"])
    assert j["status"] == "completed", j["error"]
    rows = c.get(f"/policies/{pid}/funnels").json()["funnels"]
    assert [(f["fixed_xdot"], f["fixed_y"]) for f in rows] == [A, B]
    assert all(0 < f["c_star"] <= 0.1 and f["lower_bound"] >= 0.99 and f["method"] == "hybrid" for f in rows)

    start, goal = A, B
    plan = c.post("/plan", json={"start": list(start), "goal": list(goal), "funnels": "verified",
                                 "planner": "rrt-robust", "policy_id": pid, "seed": 0}).json()
    assert plan["found"] and plan["funnels"] == "verified", plan.get("status")
    policy = fitted_policy()
    x = np.array(start, dtype=float)
    for i, s in enumerate(plan["steps"]):
        level = _level(rows, s["fixed_point"])
        assert level > 0 and s["funnel_level"] == level, (i, s["fixed_point"], s["funnel_level"], level)
        # the step's start, simulated from the plan's start with the policy on the reference path (not the
        # planner's fast model), lies in the funnel the stored c* gives its fixed point
        assert L.at(x, s["fixed_point"]) <= level, (i, L.at(x, s["fixed_point"]), level)
        u = policy(np.array([s["fixed_point"]]), np.array([x]))[0]
        status, out = step_reference(float(x[0]), float(x[1]), *map(float, u), DEFAULT_PARAMS)
        assert status.name == "OK", (i, status)
        x = np.array([out["next_xdot"], out["next_y"]])
    assert L.at(x, goal) <= GOAL_V  # and the simulated plan ends in the goal region
