"""The execute job stores its execution once, however often its driver runs: its execution and the
job's completion are one transaction, keyed by the job (against SQLite and Postgres, real Ray)."""

import os
import signal

import pytest
from sqlalchemy import text

from db.records import JobStatus
from service.runner.drivers import run_stored_job_task
from service.runner.execute import run_execution_job
from service.usecases import executions, jobs, plans
from service.usecases.errors import Conflict, NotFound
from tests.helpers import physics
from workers.jobs import JobCancelled


@pytest.fixture
def plan_id(ctx, trained):
    p = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=1, planner="rrt-robust"))
    assert p.found
    return p.id


def _queued(ctx, plan_id, **req):
    ctx.settings.sync_execution_steps = 0  # every execution a job
    return executions.request_execution(ctx, plan_id, executions.ExecutionRequest(**req))


def test_a_driver_run_again_after_the_insert_stores_nothing_twice(ctx, plan_id):
    job = _queued(ctx, plan_id, trials=3, push_sigma=0.3, plant="fast", seed=4)
    run_execution_job(ctx.store, job.id)
    first = ctx.store.jobs.require(job.id)
    assert first.status == JobStatus.COMPLETED and ctx.store.executions.count(plan_id=plan_id) == 1
    # the job handed back as running after its insert (a runner's take-over of a driver thought dead,
    # a task retried by Ray): its driver runs every trial again and stores nothing
    assert ctx.store.jobs.transition(job.id, from_status=[JobStatus.COMPLETED], to_status=JobStatus.RUNNING)
    run_execution_job(ctx.store, job.id)
    again = ctx.store.jobs.require(job.id)
    assert ctx.store.executions.count(plan_id=plan_id) == 1
    assert again.result == first.result and again.status == JobStatus.COMPLETED  # the stored one stands
    # a completed job's task run again (Ray's retry after the task's end) does not even start it
    assert run_stored_job_task(ctx.settings.database_url, job.id, 0) == "completed"
    assert ctx.store.executions.count(plan_id=plan_id) == 1


def test_an_execution_cancelled_after_its_last_trial_is_stored_once_and_stays_cancelled(ctx, plan_id, monkeypatch):
    job = _queued(ctx, plan_id, trials=2, plant="fast", seed=1)
    add = ctx.store.executions.add_for_job

    def cancelled_first(job_id, **fields):
        jobs.cancel_job(ctx, job_id)
        return add(job_id, **fields)

    monkeypatch.setattr(ctx.store.executions, "add_for_job", cancelled_first)
    with pytest.raises(JobCancelled, match="cancelled after its last result; its execution is kept"):
        run_execution_job(ctx.store, job.id)
    after = ctx.store.jobs.require(job.id)
    assert after.status == JobStatus.CANCELLED and ctx.store.executions.count(plan_id=plan_id) == 1
    assert executions.get_execution(ctx, after.result["execution_id"]).summary.trials == 2  # nothing lost


def test_a_ray_task_killed_after_the_insert_is_retried_and_the_execution_stored_once(ctx, plan_id, ray_cluster,
                                                                                     tmp_path):
    import ray

    job = _queued(ctx, plan_id, trials=5, push_sigma=0.3, plant="fast", seed=2)
    marker = str(tmp_path / "killed-once")
    ctx.store.jobs.claim(job.id, "test")  # as the runner does before it submits the task

    def task_killed_after_its_insert(database_url, job_id):
        status = run_stored_job_task(database_url, job_id, 0)
        if not os.path.exists(marker):  # the first attempt dies with everything stored: SIGKILL, no cleanup
            open(marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)
        return status

    # the runner's task options (service.runner.jobrunner), the task's trials fanned out from it
    remote = ray.remote(num_cpus=0, max_retries=1)(task_killed_after_its_insert)
    assert ray.get(remote.remote(ctx.settings.database_url, job.id)) == "completed"
    assert os.path.exists(marker), "the first attempt was not killed: the retry is not reached"
    done = ctx.store.jobs.require(job.id)
    assert done.status == JobStatus.COMPLETED and done.n_done == 5
    assert ctx.store.executions.count(plan_id=plan_id) == 1
    stored = executions.get_execution(ctx, done.result["execution_id"])
    here = executions.execute_plan(ctx, plan_id, executions.ExecutionRequest(**job.parameters["request"]))
    assert physics(stored.trials) == physics(here.trials)  # the fanned-out trials are the ones run here


def test_a_cancelled_execution_job_stops_at_its_next_progress_and_stores_nothing(ctx, plan_id, monkeypatch):
    req = executions.ExecutionRequest(trials=20, plant="fast", seed=1)
    ctx.settings.sync_execution_steps = 0
    job = executions.request_execution(ctx, plan_id, req)
    progress = ctx.store.jobs.progress
    seen = []

    def cancelled_after_the_first(job_id, n_done):
        seen.append(n_done)
        if len(seen) == 2:
            jobs.cancel_job(ctx, job_id)
        return progress(job_id, n_done)

    monkeypatch.setattr(ctx.store.jobs, "progress", cancelled_after_the_first)
    with pytest.raises(JobCancelled, match="was cancelled after 2 of 20 trials: nothing is stored"):
        run_execution_job(ctx.store, job.id, progress_every_s=0.0)
    after = ctx.store.jobs.require(job.id)
    assert seen == [1, 2] and after.status == JobStatus.CANCELLED and after.n_done == 1  # stopped at once
    assert after.result is None and ctx.store.executions.count(plan_id=plan_id) == 0
    with pytest.raises(Conflict, match="only optimisation and funnels jobs resume"):
        jobs.prepare_resume(ctx, job.id, queue=True)
    # cancelled before it started: the driver leaves it as it is
    job2 = executions.request_execution(ctx, plan_id, req)
    jobs.cancel_job(ctx, job2.id)
    with pytest.raises(JobCancelled, match="it was not started"):
        run_execution_job(ctx.store, job2.id)
    assert ctx.store.jobs.require(job2.id).status == JobStatus.CANCELLED and ctx.store.jobs.require(job2.id).n_done == 0


def test_an_execution_job_whose_plan_was_deleted_fails_with_the_reason(ctx, plan_id):
    ctx.settings.sync_execution_steps = 0
    job = executions.request_execution(ctx, plan_id, executions.ExecutionRequest(trials=2, plant="fast"))
    with ctx.store.engine.begin() as c:
        c.execute(text("DELETE FROM plans WHERE id = :p"), {"p": plan_id})
    with pytest.raises(NotFound):
        run_execution_job(ctx.store, job.id)
    failed = ctx.store.jobs.require(job.id)
    assert failed.status == JobStatus.FAILED and f"no plan with id {plan_id}" in failed.error


def test_the_execute_job_of_a_terrain_plan_runs_on_its_terrain(ctx, trained):
    """A stairs plan's execution queued as a job: stored naming the stairs, its trials the terrain's (the same as
    the execution run in the request, trial for trial: both seeded alike)."""
    p = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=(3.0, 1.3), terrain="stairs", goal_x=5.0,
                                                seed=1))
    req = {"trials": 2, "plant": "fast", "controller": "online-foothold", "seed": 2}
    here = executions.execute_plan(ctx, p.id, executions.ExecutionRequest(**req))
    job = _queued(ctx, p.id, **req)
    run_execution_job(ctx.store, job.id)
    assert ctx.store.jobs.require(job.id).status == JobStatus.COMPLETED
    (stored,) = [e for e in ctx.store.executions.list(plan_id=p.id) if e.id != here.id]
    ex = executions.get_execution(ctx, stored.id)
    assert ex.terrain_id == p.terrain_id and ex.summary.success_rate == 1.0
    def steps(e):  # all but the time each decision took
        return [[r.model_dump(exclude={"solve_ms"}) for r in t.records] for t in e.trials]

    assert steps(ex) == steps(here)
    assert all(r.foothold is not None and r.apex is not None for t in ex.trials for r in t.records)
