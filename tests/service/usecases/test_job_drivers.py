"""One mapping from job kind to driver: every kind has one, and a kind without one fails its job
with a message (it used to fall through to a training run)."""

import pytest

from db.records import JobKind, JobStatus
from service.usecases import job_drivers, jobs
from service.usecases.errors import WorkFailed


def test_every_kind_has_its_driver():
    assert set(job_drivers.DRIVERS) == set(JobKind)


def test_a_kind_without_a_driver_fails_its_job_and_trains_nothing(ctx, monkeypatch):
    monkeypatch.delitem(job_drivers.DRIVERS, JobKind.TRAIN)
    job = ctx.store.jobs.create(kind=JobKind.TRAIN, parameters={"job_ids": []}, n_total=1)
    with pytest.raises(WorkFailed, match=f"job {job.id} is a train job, which no driver here runs"):
        jobs.run_job(ctx, job.id)
    failed = ctx.store.jobs.require(job.id)
    assert failed.status == JobStatus.FAILED and "no driver here runs" in failed.error
    assert ctx.store.policies.get(None, with_checkpoint=False) is None  # no training ran
    # the runner's Ray task body says the same through the job's status
    other = ctx.store.jobs.create(kind=JobKind.TRAIN, parameters={"job_ids": []}, n_total=1)
    assert jobs.run_stored_job_task(ctx.settings.database_url, other.id, 0) == "failed"
