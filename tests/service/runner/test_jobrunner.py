"""The API's job runner driven directly (poll by poll), its Ray calls recorded by a stand-in, on both
stores: what it claims, submits, takes over, fails, stops and hands back."""

from __future__ import annotations

from datetime import timedelta

import pytest

from db.models import Job, utcnow
from db.records import JobKind, JobStatus
from service.settings import Settings
from service.runner import jobrunner
from service.runner.jobrunner import JobRunner


class FakeRay:
    """ray.wait/get/cancel over refs the test finishes by hand."""

    def __init__(self):
        self.done: set = set()
        self.failed: dict = {}
        self.cancelled: list = []

    def wait(self, refs, num_returns, timeout):
        return [r for r in refs if r in self.done or r in self.failed], []

    def get(self, ref):
        if ref in self.failed:
            raise self.failed[ref]
        return "completed"



class Hosts:
    """The runner's driver actors (driver_hosts.DriverHosts): what it hands them, stops and releases."""

    def __init__(self, ray: FakeRay):
        self.ray = ray
        self.calls: list[int] = []
        self.released: list = []
        self.closed = False

    def remote(self, url, job_id, retry):
        self.calls.append(job_id)
        return f"ref-{job_id}-{len(self.calls)}"

    def stop(self, ref):
        self.ray.cancelled.append(ref)
        self.ray.done.add(ref)

    def release(self, ref):
        self.released.append(ref)

    def close(self):
        self.closed = True


class Runner(JobRunner):
    def __init__(self, store, settings):
        super().__init__(store, settings)
        self.ray = FakeRay()
        self._hosts = Hosts(self.ray)

    def _ray(self):
        return self.ray


@pytest.fixture
def runner(store, db_url):
    return Runner(store, Settings(database_url=db_url, stale_job_seconds=60, run_jobs=False))


def _job(store, status=JobStatus.QUEUED):
    return store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=10, status=status).id


def _beat_at(store, job_id, seconds_ago):
    from sqlalchemy import update

    store.tx.run(lambda s: s.execute(update(Job).where(Job.id == job_id)
                                     .values(heartbeat_at=utcnow() - timedelta(seconds=seconds_ago))))


def _age(store, job_id, seconds):
    """Make a job's last update `seconds` old (as a driver that died would leave it)."""
    from sqlalchemy import update

    store.tx.run(lambda s: s.execute(update(Job).where(Job.id == job_id)
                                     .values(updated_at=utcnow() - timedelta(seconds=seconds))))


def test_a_queued_job_is_claimed_and_submitted_once(store, runner):
    j = _job(store)
    runner.poll()
    runner.poll()
    job = store.jobs.get(j)
    assert runner._hosts.calls == [j] and job.status == JobStatus.RUNNING and job.runner == runner.name
    assert job.started_at is not None and job.heartbeat_at is not None


def test_two_runners_claim_a_job_once(store, db_url):
    settings = Settings(database_url=db_url, stale_job_seconds=60, run_jobs=False)
    a, b = Runner(store, settings), Runner(store, settings)
    jobs = [_job(store) for _ in range(3)]
    a.poll()
    b.poll()
    assert sorted(a._hosts.calls) == jobs and b._hosts.calls == []


def test_a_job_is_taken_over_when_its_heartbeat_stops_not_its_progress(store, runner):
    beating, silent, legacy = (_job(store, JobStatus.RUNNING) for _ in range(3))
    for j in (beating, silent, legacy):
        _age(store, j, 3600)  # no progress for an hour (a long training epoch stores no rows)
    store.jobs.heartbeat(beating, "another process")  # but its driver says it is alive
    _beat_at(store, silent, 61)  # this one's driver went silent a minute ago
    runner.poll()
    assert sorted(runner._hosts.calls) == [silent, legacy]  # legacy: no heartbeat ever, no progress for an hour
    assert store.jobs.get(silent).runner == runner.name
    assert not store.jobs.take_over(silent, "a third", silent_for=60)  # its new heartbeat is fresh: one winner


def test_a_task_that_died_marks_its_job_failed_with_the_reason(store, runner):
    j = _job(store)
    runner.poll()
    ref = runner._refs[j]
    runner.ray.failed[ref] = RuntimeError("worker died\nTraceback ...")
    runner.poll()
    job = store.jobs.get(j)
    assert job.status == JobStatus.FAILED and job.error == "RuntimeError: worker died" and j not in runner._refs
    assert runner._hosts.released == [ref]  # its actor goes with it


def test_a_finished_task_leaves_its_job_as_the_driver_wrote_it(store, runner):
    j = _job(store)
    runner.poll()
    store.jobs.update(j, status=JobStatus.COMPLETED)  # what the driver does at its end
    runner.ray.done.add(runner._refs[j])
    runner.poll()
    assert store.jobs.get(j).status == JobStatus.COMPLETED and runner._refs == {}


def test_a_cancelled_job_is_stopped_by_force_after_its_grace_period(store, runner, monkeypatch):
    j = _job(store)
    runner.poll()
    ref = runner._refs[j]
    store.jobs.transition(j, from_status=[JobStatus.RUNNING], to_status=JobStatus.CANCELLED)
    monkeypatch.setattr(jobrunner, "CANCEL_GRACE_SECONDS", 3600.0)
    runner.poll()
    assert runner.ray.cancelled == [] and j in runner._refs  # the driver may still stop by itself
    monkeypatch.setattr(jobrunner, "CANCEL_GRACE_SECONDS", -1.0)
    runner.poll()
    assert runner.ray.cancelled == [ref] and j not in runner._refs
    assert store.jobs.get(j).status == JobStatus.CANCELLED


def test_shutdown_hands_running_jobs_back_to_the_queue(store, runner, monkeypatch):
    import ray

    j = _job(store)
    runner.poll()
    fake = runner.ray
    monkeypatch.setattr(ray, "wait", fake.wait)
    runner.shutdown()
    job = store.jobs.get(j)
    assert job.status == JobStatus.QUEUED and job.finished_at is None and runner._refs == {}
    assert fake.cancelled == [f"ref-{j}-1"] and runner._hosts.closed
