"""An execute job's trials fanned out over Ray tasks are the trials of one process, value for value
(each trial seeded by (seed, index)), and its progress moves as chunks finish (real Ray, SQLite and
Postgres)."""

import pytest

from db.records import JobStatus
from service.runner.execute import run_execution_job
from service.usecases import executions, plans
from tests.helpers import physics

#: What differs between any two runs, one process or many: wall-clock timings.
TIMINGS = {"elapsed_s", "solve_ms_median", "solve_ms_p99"}


@pytest.fixture
def plan_id(ctx, trained):
    p = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=1, planner="rrt-robust"))
    assert p.found
    return p.id


@pytest.mark.parametrize("controller, plant", [("feedback", "reference"), ("open-loop", "fast")])
def test_fanned_out_trials_are_the_trials_of_one_process(ctx, plan_id, ray_cluster, monkeypatch, controller, plant):
    req = executions.ExecutionRequest(trials=10, push_sigma=0.4, plant=plant, seed=7, controller=controller)
    here = executions.execute_plan(ctx, plan_id, req)  # in this process, one trial after another
    ctx.settings.sync_execution_steps = 0
    job = executions.request_execution(ctx, plan_id, req)
    progress, seen = ctx.store.jobs.progress, []

    def recorded(job_id, n_done):
        seen.append(n_done)
        return progress(job_id, n_done)

    monkeypatch.setattr(ctx.store.jobs, "progress", recorded)
    # chunks of 3, 3, 3 and 1 trials, four Ray tasks on two CPUs
    run_execution_job(ctx.store, job.id, fan_out=True, progress_every_s=0.0, chunk_size=3)
    done = ctx.store.jobs.require(job.id)
    assert done.status == JobStatus.COMPLETED and done.n_done == 10
    fanned = executions.get_execution(ctx, done.result["execution_id"])
    assert [t.index for t in fanned.trials] == list(range(10))
    assert physics(fanned.trials) == physics(here.trials)  # every step of every trial
    assert ([t.model_dump(exclude={"records"}) for t in fanned.trials]
            == [t.model_dump(exclude={"records"}) for t in here.trials])
    assert fanned.summary.model_dump(exclude=TIMINGS) == here.summary.model_dump(exclude=TIMINGS)
    # no two trials alike (each has its own seeded pushes), so a trial stored under another's index would fail above
    assert len({repr(steps) for steps in physics(here.trials)}) == len(here.trials), "trials alike: order untested"
    # progress as chunks finish: four reports, each more trials, the last all of them
    assert len(seen) == 4 and seen == sorted(set(seen)) and seen[-1] == 10


def test_fanning_out_without_ray_is_a_clear_error(ctx, plan_id, monkeypatch):
    import ray

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    ctx.settings.sync_execution_steps = 0
    job = executions.request_execution(ctx, plan_id, executions.ExecutionRequest(trials=2, plant="fast"))
    with pytest.raises(RuntimeError, match="fanning trials out needs Ray"):
        run_execution_job(ctx.store, job.id, fan_out=True)
    failed = ctx.store.jobs.require(job.id)
    assert failed.status == JobStatus.FAILED and "needs Ray" in failed.error
    assert ctx.store.executions.count(plan_id=plan_id) == 0
