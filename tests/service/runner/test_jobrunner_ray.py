"""The API's job runner on the suite's real Ray cluster, on both stores: what its shutdown hands back
(a job it was running goes back to the queue, also when the cancel reached its driver first and the
driver marked it interrupted; a job a user cancelled stays cancelled), and that the next runner
finishes a handed-back job with every row once. test_jobrunner.py drives the same runner poll by poll
with a stand-in for Ray."""

from __future__ import annotations

import time

import pytest
import ray

from db.records import JobKind, JobStatus
from service.settings import Settings
from service.runner.jobrunner import JobRunner
from tests.helpers import LONG_JOB, assert_store_checks
from workers.jobs import INTERRUPTED
from workers.jobspec import OptimiseJobSpec


@pytest.fixture
def settings(db_url, ray_cluster):
    return Settings(database_url=db_url, ray_address=ray_cluster, stale_job_seconds=60, run_jobs=False,
                    db_retry_seconds=0)


def _long_job(store) -> int:
    spec = OptimiseJobSpec(**LONG_JOB)
    return store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total).id


def _until(condition, what: str, seconds: float = 120.0) -> None:
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting until {what}"
        time.sleep(0.05)


def _dead(actor) -> bool:
    try:
        ray.get(actor.ready.remote(), timeout=60)
    except ray.exceptions.RayActorError:
        return True
    return False


def _running_with_rows(store, runner, job_id) -> None:
    """Submit the job on Ray and wait until its driver has written rows (so the interruption lands mid-job)."""
    runner.poll()
    assert job_id in runner._refs, "the runner did not submit the job"
    _until(lambda: store.samples.count(job_id=job_id) >= 20, "the job wrote rows")
    assert store.jobs.get(job_id).status == JobStatus.RUNNING, "the job ended before it was interrupted"


def _finish_with_a_new_runner(store, settings, job_id) -> None:
    nxt = JobRunner(store, settings)
    nxt.poll()
    assert job_id in nxt._refs, "the next runner did not take the job back up"
    ray.get(nxt._refs[job_id], timeout=300)
    nxt.poll()
    job = store.jobs.get(job_id)
    rows = store.samples.page(job_id=job_id, limit=10_000)
    assert job.status == JobStatus.COMPLETED and job.n_done == job.n_total == len(rows)
    assert len({(r.fixed_point_id, r.ic_index) for r in rows}) == len(rows)  # none lost, none twice
    assert_store_checks(store)


def test_shutdown_hands_a_running_job_back_and_the_next_runner_finishes_it(store, settings):
    job_id = _long_job(store)
    runner = JobRunner(store, settings)
    _running_with_rows(store, runner, job_id)
    runner.shutdown()
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.QUEUED and job.error is None and job.finished_at is None and runner._refs == {}
    kept = store.samples.count(job_id=job_id)
    assert kept == job.n_done and 0 < kept < job.n_total  # counted from its rows when it stopped
    _finish_with_a_new_runner(store, settings, job_id)


def test_a_job_its_driver_marked_interrupted_is_queued_again_at_shutdown(store, settings):
    job_id = _long_job(store)
    runner = JobRunner(store, settings)
    _running_with_rows(store, runner, job_id)
    # As a driver marks its job on a KeyboardInterrupt (Ctrl-C; a task's cancel without force was one, when
    # the runner's own cancel reached it before the hand-back): the driver then stops, seeing the row.
    assert store.jobs.transition(job_id, from_status=[JobStatus.RUNNING], to_status=JobStatus.CANCELLED,
                                 error=INTERRUPTED)
    job = store.jobs.get(job_id)
    assert (job.status, job.error) == (JobStatus.CANCELLED, INTERRUPTED)
    runner.shutdown()
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.QUEUED and job.error is None and runner._refs == {}
    assert job.n_done == store.samples.count(job_id=job_id) < job.n_total


def test_a_job_a_user_cancelled_stays_cancelled_at_shutdown(store, settings):
    job_id = _long_job(store)
    runner = JobRunner(store, settings)
    _running_with_rows(store, runner, job_id)
    assert store.jobs.transition(job_id, from_status=[JobStatus.RUNNING], to_status=JobStatus.CANCELLED,
                                 error="cancelled by the user")
    runner.shutdown()
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.CANCELLED and job.error == "cancelled by the user" and runner._refs == {}
    assert job.n_done == store.samples.count(job_id=job_id) < job.n_total
    JobRunner(store, settings).poll()  # nothing to take up: the job is not queued
    assert store.jobs.get(job_id).status == JobStatus.CANCELLED



def test_a_job_stopped_by_force_loses_its_driver_and_its_solves_and_then_a_spare_waits_warm(store, settings):
    job_id = _long_job(store)
    runner = JobRunner(store, settings)
    _running_with_rows(store, runner, job_id)
    ref = runner._refs[job_id]
    actor = runner._hosts._hosts[ref]
    assert runner._hosts._spare is None  # none beside a running job: its solves have the cores
    runner._hosts.stop(ref)  # what the runner does to a cancelled job whose driver outlived its grace
    spare = runner._hosts._spare  # the runner is idle: the next job's is started
    assert spare is not None and ray.get(spare.ready.remote(), timeout=120)  # its imports done
    with pytest.raises(ray.exceptions.RayError):
        ray.get(ref, timeout=60)
    with pytest.raises(ray.exceptions.RayActorError):
        ray.get(actor.ready.remote(), timeout=60)  # its process is gone
    # and so are its solves: the cluster's CPUs come back while the job is far from done
    _until(lambda: ray.available_resources().get("CPU", 0) == ray.cluster_resources()["CPU"], "the solves stopped",
           seconds=30)
    kept = store.samples.count(job_id=job_id)
    assert 0 < kept < store.jobs.get(job_id).n_total
    runner.poll()  # the dead driver's job ends, with the reason
    job = store.jobs.get(job_id)
    # Failed by the runner (TaskCancelledError: the kill came first), or cancelled by the driver itself as on Ctrl-C
    # (the recursive cancel reached its thread before the kill; seen in one CI run of this session): either way
    # not running, with why, and resumable from its rows
    assert job_id not in runner._refs and job.error, job
    assert job.status == JobStatus.FAILED or (job.status == JobStatus.CANCELLED and job.error == INTERRUPTED), job
    assert store.samples.count(job_id=job_id) == kept  # nothing written after its driver went
    runner.shutdown()
    # the spare goes with the runner (ray.kill lands asynchronously: a call just after may still be answered;
    # one CI run on a loaded machine saw that)
    _until(lambda: _dead(spare), "the spare to go with the runner", seconds=60)
