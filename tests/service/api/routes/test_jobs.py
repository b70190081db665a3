"""Jobs over REST: submitted, run on Ray without blocking, polled to completion, surviving a restart."""

import time

import pytest

from tests.helpers import LONG_JOB_FIXED_POINTS, LONG_JOB_GRID, LONG_JOB_N, ChunkHold, Threads, wait_until

LONG = {"fixed_points": LONG_JOB_FIXED_POINTS, "grid": LONG_JOB_GRID, "chunk_size": 5}


#: Its chunks wait while a test holds them (tests.helpers.ChunkHold): a long job cannot complete
#: before the test has stopped or cancelled it, on any machine.
HELD = LONG_JOB_FIXED_POINTS[-1]


def _wait_for_rows(client, job_id, n, timeout=120.0):
    """Wait on the job's state (not a clock): at least n rows stored, or the job finished."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        j = client.get(f"/jobs/{job_id}").json()
        if j["n_done"] >= n or j["status"] in ("completed", "failed", "cancelled"):
            return j
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} stored fewer than {n} rows in {timeout} s")


def _poll(client, job_id, timeout=600.0, until=("completed", "failed", "cancelled")):
    deadline = time.time() + timeout
    while time.time() < deadline:
        j = client.get(f"/jobs/{job_id}").json()
        if j["status"] in until:
            return j
        time.sleep(0.3)
    raise AssertionError(f"job {job_id} still {j['status']} after {timeout} s")


def test_optimise_then_train_over_rest(make_client, ray_cluster):
    client = make_client(run_jobs=True, job_poll_seconds=0.2)
    r = client.post("/jobs/optimise", json={"fixed_points": [[3.0, 1.5], [4.0, 1.4]], "grid": [3, 7]})
    # answered without waiting for the job: it is queued, nothing done yet (a clock here would only
    # measure the machine: a fresh checkout's first request once took 6 s compiling numba)
    assert r.status_code == 202 and r.json()["status"] == "queued" and r.json()["n_total"] == 42
    job_id = r.json()["job_id"]
    assert client.get("/health").status_code == 200  # the API keeps serving meanwhile
    j = _poll(client, job_id)
    assert j["status"] == "completed" and j["n_done"] == j["n_total"] == 42 and j["progress"] == 1.0
    assert client.get("/samples", params={"job_id": job_id}).json()["total"] == 42
    r = client.post("/jobs/train", json={"job_ids": [job_id], "epochs": 50, "ensemble": 1, "funnel_samples": 300})
    assert r.status_code == 202
    t = _poll(client, r.json()["job_id"])
    assert t["status"] == "completed", t["error"]
    pid = t["result"]["policy_id"]
    assert client.get("/policies/latest").json()["id"] == pid
    # the training queued the verification of its funnels, a job of its own, run by the runner too
    f = _poll(client, t["result"]["funnels_job_id"])
    assert f["kind"] == "funnels" and f["status"] == "completed", f["error"]
    funnels = client.get(f"/policies/{pid}/funnels").json()["funnels"]
    assert [(x["fixed_xdot"], x["fixed_y"]) for x in funnels] == [(3.0, 1.5), (4.0, 1.4)]
    assert all(x["n"] == 300 and x["method"] == "hybrid" and 0 <= x["c_star"] <= 1 for x in funnels)
    page = client.get("/jobs").json()
    assert [x["id"] for x in page["items"]][:3] == [f["id"], t["id"], job_id] and page["total"] == 3


def test_a_job_records_the_code_version_and_machine_it_was_submitted_with(client):
    import platform

    from service import __version__

    job = client.post("/jobs/optimise", json={"fixed_points": [[3, 1.5]], "grid": [2, 3]}).json()["job_id"]
    got = client.get(f"/jobs/{job}").json()["provenance"]
    assert got["version"] == __version__ and got["host"] == platform.node()
    assert got["python"] == platform.python_version() and (got["commit"] is None or len(got["commit"]) >= 40)


def test_bad_job_requests(client):
    assert client.post("/jobs/optimise", json={}).status_code == 422
    r = client.post("/jobs/optimise", json={"fixed_points": [[3, 1.5]], "alpha": 2})
    assert r.status_code == 422
    r = client.post("/jobs/train", json={"job_ids": [77]})
    assert r.status_code == 404 and "no optimisation job with id 77" in r.json()["detail"]
    r = client.post("/jobs/train", json={})
    assert r.status_code == 409 and "no optimisation job to train on" in r.json()["detail"]
    assert client.get("/jobs/77").status_code == 404


@pytest.mark.slow
def test_a_running_job_survives_a_restart_of_the_api(make_client, db_url, ray_cluster):
    from db.store import Store

    with ChunkHold(HELD):
        first = make_client(run_jobs=True, job_poll_seconds=0.2)
        job_id = first.post("/jobs/optimise", json=LONG).json()["job_id"]
        _wait_for_rows(first, job_id, 20)
        # the API process stops with the job half done: it hands the job back, it does not wait for it
        stopping = Threads(lambda: first.__exit__(None, None, None), 1)
        stopping.join(timeout=120)
        store = Store(db_url)
        before = store.jobs.get(job_id)
        n_stored = store.samples.count(job_id=job_id)
        store.close()
    assert before.status.value == "queued" and 20 <= n_stored < LONG_JOB_N  # handed back, rows kept
    second = make_client(run_jobs=True, job_poll_seconds=0.2)
    j = _poll(second, job_id)
    assert j["status"] == "completed" and j["n_done"] == j["n_total"] == LONG_JOB_N
    assert second.get("/samples", params={"job_id": job_id}).json()["total"] == LONG_JOB_N


@pytest.mark.slow
def test_cancel_stops_a_running_job_keeps_its_rows_and_resume_finishes_it(make_client, ray_cluster):
    c = make_client(run_jobs=True, job_poll_seconds=0.2)
    with ChunkHold(HELD):
        job_id = c.post("/jobs/optimise", json=LONG).json()["job_id"]
        _wait_for_rows(c, job_id, 20)
        r = c.post(f"/jobs/{job_id}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelled"
        # its tasks stop: the runner lets go of the job (its driver task ended: nothing writes rows after)
        runner = c.app.state.runner
        wait_until(lambda: job_id not in runner._refs, "the runner letting go of the cancelled job", timeout=60)
        last = c.get("/samples", params={"job_id": job_id}).json()["total"]
    assert 20 <= last < LONG_JOB_N
    j = c.get(f"/jobs/{job_id}").json()
    assert j["status"] == "cancelled" and j["n_done"] == last  # counted as it stopped
    assert c.post(f"/jobs/{job_id}/cancel").json()["status"] == "cancelled"  # again: no change
    assert c.delete(f"/jobs/{job_id + 1}").status_code == 404
    r = c.post(f"/jobs/{job_id}/resume")
    assert r.status_code == 202 and r.json()["status"] == "queued"
    j = _poll(c, job_id)
    assert j["status"] == "completed" and j["n_done"] == j["n_total"] == LONG_JOB_N
    assert c.get("/samples", params={"job_id": job_id}).json()["total"] == LONG_JOB_N
    assert c.post(f"/jobs/{job_id}/cancel").status_code == 409  # completed: nothing to cancel
    d = c.delete(f"/jobs/{job_id}")
    assert d.status_code == 200 and d.json()["samples_deleted"] == LONG_JOB_N
    assert c.get(f"/jobs/{job_id}").status_code == 404 and c.get("/samples").json()["total"] == 0
