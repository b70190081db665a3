"""One mapping from job kind to driver: every kind has one, and a kind without one fails its job
with a message (it used to fall through to a training run); the skeleton's refusals; chaining, a runner rule."""

import pytest

from db.records import JobKind, JobStatus
from service.runner import drivers as job_drivers
from service.usecases.errors import WorkFailed
from tests.service.usecases.conftest import QUICK_POLICY
from workers.jobs import JobFailed


def test_every_kind_has_its_driver():
    assert set(job_drivers.DRIVERS) == set(JobKind)


def test_a_kind_without_a_driver_fails_its_job_and_trains_nothing(ctx, monkeypatch):
    monkeypatch.delitem(job_drivers.DRIVERS, JobKind.TRAIN)
    job = ctx.store.jobs.create(kind=JobKind.TRAIN, parameters={"job_ids": []}, n_total=1)
    with pytest.raises(WorkFailed, match=f"job {job.id} is a train job, which no driver here runs"):
        job_drivers.run_job(ctx, job.id)
    failed = ctx.store.jobs.require(job.id)
    assert failed.status == JobStatus.FAILED and "no driver here runs" in failed.error
    assert ctx.store.policies.get(None, with_checkpoint=False) is None  # no training ran
    # the runner's Ray task body says the same through the job's status
    other = ctx.store.jobs.create(kind=JobKind.TRAIN, parameters={"job_ids": []}, n_total=1)
    assert job_drivers.run_stored_job_task(ctx.settings.database_url, other.id, 0) == "failed"


def test_a_job_whose_parameters_do_not_read_fails_with_the_reason(ctx):
    job = ctx.store.jobs.create(kind=JobKind.FUNNELS, parameters={"policy_id": 1}, n_total=1)  # no fixed points
    with pytest.raises(WorkFailed, match=f"job {job.id}'s parameters do not read: KeyError"):
        job_drivers.run_job(ctx, job.id)
    failed = ctx.store.jobs.require(job.id)
    assert failed.status == JobStatus.FAILED and "parameters do not read" in failed.error


def test_a_driver_handed_another_kind_refuses_it_by_name(ctx):
    from workers.funnels_job import run_funnels_job

    job = ctx.store.jobs.create(kind=JobKind.TRAIN, parameters={"job_ids": []}, n_total=1)
    with pytest.raises(JobFailed, match=f"job {job.id} is a train job, not a funnels job"):
        run_funnels_job(ctx.store, job.id)
    assert ctx.store.jobs.require(job.id).status == JobStatus.QUEUED  # not started, not failed


def test_training_is_followed_by_its_funnels_job_by_the_runner_rule_not_by_the_driver(ctx, trained, tmp_path):
    from workers.jobspec import TrainJobSpec
    from workers.train import run_train_job

    def train_job() -> int:
        spec = TrainJobSpec(config=QUICK_POLICY, checkpoint_dir=str(tmp_path / "ck"), verify_funnels=True,
                            funnel_samples=300, funnel_method="reference")
        return ctx.store.jobs.create(kind=JobKind.TRAIN, parameters=spec.as_dict(), n_total=1).id

    alone = run_train_job(ctx.store, train_job())  # the driver by itself queues nothing
    assert alone.funnels_job_id is None and ctx.store.jobs.count(kind=JobKind.FUNNELS) == 0
    said = []
    job_id = train_job()
    out = job_drivers.run_stored_job(ctx.store, job_id, job_drivers.RunOptions(log=said.append))
    funnels = ctx.store.jobs.require(out.funnels_job_id)
    assert funnels.kind == JobKind.FUNNELS and funnels.status == JobStatus.QUEUED
    assert funnels.parameters["policy_id"] == out.policy_id and funnels.parameters["n"] == 300
    assert funnels.parameters["method"] == "reference"  # the training's choice of path, passed on
    done = ctx.store.jobs.require(job_id)
    assert done.status == JobStatus.COMPLETED and done.result["funnels_job_id"] == out.funnels_job_id
    assert said[-1] == f"queued job {out.funnels_job_id}: the funnels of policy {out.policy_id} (c* per fixed point)"
