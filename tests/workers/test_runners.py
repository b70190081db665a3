"""`hopper runner` processes against one Postgres: two runners and two jobs at once run each job once;
a runner SIGKILLed mid-job has its job taken over by another once the job's heartbeat stops."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from db.records import JobKind, JobStatus
from db.store import Store
from tests.helpers import LONG_JOB, ChunkHold, assert_store_checks, physics, wait_until
from workers.jobspec import OptimiseJobSpec

HOPPER = os.path.join(os.path.dirname(sys.executable), "hopper")
MEDIUM = dict(fixed_points=[(3.0, 1.5), (4.0, 1.4)], sampler={"kind": "grid", "levels": 3, "angles": 12}, chunk_size=6)


def _runner(db_url, ray_cluster, **env):
    return subprocess.Popen([HOPPER, "runner", "--db", db_url, "--ray-address", ray_cluster],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "HOPPER_JOB_POLL_SECONDS": "0.2", **env})


def _queued(store, spec_fields) -> tuple[int, OptimiseJobSpec]:
    spec = OptimiseJobSpec(**spec_fields)
    return store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total).id, spec


def _wait(store, job_ids, until, timeout=240.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        jobs = [store.jobs.get(j) for j in job_ids]
        if all(until(j) for j in jobs):
            return jobs
        time.sleep(0.3)
    raise AssertionError(f"jobs {job_ids} did not get there in {timeout} s: {[j.status.value for j in jobs]}")


def _stop(proc) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    return err


@pytest.fixture
def pg_store(pg_database):
    store = Store(pg_database)
    store.migrate()
    yield store, pg_database
    store.close()


@pytest.mark.slow
def test_two_runners_two_jobs_each_run_once(pg_store, ray_cluster):
    store, url = pg_store
    jobs = [_queued(store, MEDIUM) for _ in range(2)]
    ids = [j for j, _ in jobs]
    # (no take-over here, the next test has one: under a load of 30 on 2 cores a job's heartbeat once
    # fell silent for the default 30 s and the other runner took it over, submitting each job twice)
    runners = [_runner(url, ray_cluster, HOPPER_STALE_JOB_SECONDS="900") for _ in range(2)]
    try:
        done = _wait(store, ids, lambda j: j.status.finished)
    finally:
        logs = [_stop(r) for r in runners]
    assert all(j.status == JobStatus.COMPLETED for j in done), [(j.id, j.status, j.error) for j in done]
    taken = [int(m) for log in logs for m in re.findall(r"submitting job (\d+)", log)]
    assert sorted(taken) == sorted(ids), logs  # each job submitted once, by one of the two
    for (j, spec) in jobs:
        assert store.samples.count(job_id=j) == spec.n_total
    assert_store_checks(store)


@pytest.mark.slow
def test_a_killed_runners_job_is_taken_over_after_its_heartbeat_stops(pg_store, ray_cluster):
    store, url = pg_store
    job_id, spec = _queued(store, LONG_JOB)
    with ChunkHold(LONG_JOB["fixed_points"][-1]):  # the job cannot complete before its runner is killed
        first = _runner(url, ray_cluster)
        try:
            _wait(store, [job_id], lambda j: j.n_done >= 20 or j.status.finished)
        finally:
            first.kill()  # SIGKILL: no hand-back; its Ray driver task dies with its owner
            first.communicate(timeout=60)
        job = store.jobs.get(job_id)
    assert job.status == JobStatus.RUNNING and job.runner and job.heartbeat_at is not None
    n_at_kill = store.samples.count(job_id=job_id)
    second = _runner(url, ray_cluster, HOPPER_STALE_JOB_SECONDS="4")
    try:
        done = _wait(store, [job_id], lambda j: j.status.finished)[0]
    finally:
        log = _stop(second)
    assert done.status == JobStatus.COMPLETED, done.error
    assert f"submitting job {job_id}" in log and done.runner != job.runner
    assert store.samples.count(job_id=job_id) == spec.n_total >= n_at_kill
    assert_store_checks(store)


def _between(job, n_total: int):
    """The job, once it has finished or shows progress strictly between none and all; else None."""
    return job if job.status.finished or 0 < job.n_done < n_total else None


@pytest.mark.slow
def test_a_runner_runs_an_execution_job_with_progress(pg_store, ray_cluster):
    from service.settings import Settings
    from service.usecases import executions, plans
    from service.usecases.context import Context
    from tests.fitted import add_fitted
    from tests.helpers import store_paper_table

    store, url = pg_store
    store_paper_table(store)
    add_fitted(store)  # the session's fitted policy: a good one, not fitted again here
    ctx = Context(Settings(database_url=url, run_jobs=False, sync_execution_steps=0), store)
    plan = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=1, planner="rrt-robust"))
    req = executions.ExecutionRequest(trials=150, push_sigma=0.3, seed=4)  # reference plant: a few seconds
    job = executions.request_execution(ctx, plan.id, req)
    runner = _runner(url, ray_cluster)
    try:
        # the chunk holding the last trial waits (tests.helpers.ChunkHold): the job cannot complete before
        # the test has seen its progress between the first and the last trial, however fast the machine
        with ChunkHold(trial=req.trials - 1):
            mid = wait_until(lambda: _between(store.jobs.require(job.id), req.trials),
                             "the execution job's progress between its first and last trial", timeout=240)
        j = _wait(store, [job.id], lambda j: j.status.finished)[0]
    finally:
        _stop(runner)
    assert mid.status == JobStatus.RUNNING and 0 < mid.n_done < req.trials, (mid.status, mid.n_done, mid.error)
    assert j.status == JobStatus.COMPLETED and j.n_done == req.trials, (j.status, j.error)
    ex = executions.get_execution(ctx, j.result["execution_id"])
    here = executions.execute_plan(ctx, plan.id, req)
    assert physics(ex.trials) == physics(here.trials)


def _descendants(pid: int) -> set[int]:
    """Every process below pid now (from /proc: the Ray processes a runner's private cluster started)."""
    parents = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    parents[int(d)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                pass
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pids: set[int]) -> set[int]:
    def running(p):
        try:
            with open(f"/proc/{p}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0] != "Z"
        except OSError:
            return False

    return {p for p in pids if running(p)}


@pytest.mark.slow
def test_sigterm_to_a_runner_on_its_own_ray_cluster_hands_its_job_back_and_stops_the_cluster(tmp_path):
    # found by a new user: with a private cluster, Ray's C-level SIGTERM handler replaced the runner's, so
    # SIGTERM aborted it (exit 134) with its job still running and Ray's agents left behind
    url = f"sqlite:///{tmp_path / 'h.db'}"
    store = Store(url)
    store.migrate()
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    proc = subprocess.Popen([HOPPER, "runner", "--db", url], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**env, "HOPPER_JOB_POLL_SECONDS": "0.2", "HOPPER_RAY_NUM_CPUS": "1"})
    try:
        with ChunkHold(MEDIUM["fixed_points"][0]) as hold:
            job_id, _ = _queued(store, MEDIUM)
            hold.wait_entered(timeout=240)  # claimed, its driver started, a chunk under way
            ray_processes = _descendants(proc.pid)
            assert store.jobs.get(job_id).status == JobStatus.RUNNING and ray_processes
            err = _stop(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err[-3000:]
    assert "stopped; its running jobs are queued again" in err and "SIGTERM received" not in err, err[-3000:]
    assert store.jobs.get(job_id).status == JobStatus.QUEUED
    try:
        wait_until(lambda: not _alive(ray_processes), "the runner's Ray processes to end", timeout=30, every=0.5)
    except AssertionError:
        left = {p: open(f"/proc/{p}/cmdline").read().replace("\0", " ")[:120] for p in _alive(ray_processes)}
        for p in left:
            os.kill(p, signal.SIGKILL)
        raise AssertionError(f"left running: {left}") from None
    store.close()
