"""The execution use cases, once, against SQLite and Postgres."""

import pytest
from pydantic import ValidationError

from db.records import JobKind, JobStatus
from service.runner.drivers import run_job
from service.usecases import database, executions, plans
from service.usecases.errors import Conflict, NotFound
from service.usecases.job_views import JobView
from tests.helpers import physics


@pytest.fixture
def plan_id(ctx, trained):
    p = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=1, planner="rrt-robust"))
    assert p.found
    return p.id


def test_execute_store_and_read_back(ctx, plan_id):
    req = executions.ExecutionRequest(trials=4, push_sigma=0.2, plant="fast", seed=5, controller="replan")
    ex = executions.execute_plan(ctx, plan_id, req)
    assert ex.plan_id == plan_id and ex.summary.trials == 4 and len(ex.trials) == 4
    assert ex.parameters["push_sigma"] == 0.2 and ex.parameters["controller"] == "replan"
    back = executions.get_execution(ctx, ex.id)
    assert back.summary == ex.summary and back.trials == ex.trials  # every step of every trial, stored
    assert executions.get_execution(ctx, ex.id, include_trials=False).trials is None
    page = executions.list_executions(ctx, executions.ExecutionsQuery(plan_id=plan_id))
    assert [e.id for e in page.items] == [ex.id] and page.total == 1
    assert executions.execution_figure(ctx, ex.id)[:8] == b"\x89PNG\r\n\x1a\n"
    assert executions.execution_animation(ctx, ex.id, trial=1)[:6] in (b"GIF89a", b"GIF87a")
    with pytest.raises(NotFound, match="has no trial 9"):
        executions.execution_animation(ctx, ex.id, trial=9)
    # the same seed gives the same trials
    again = executions.execute_plan(ctx, plan_id, req)
    assert physics(again.trials) == physics(ex.trials)


def test_the_old_name_feedback_is_the_policys_controller_stored_under_its_new_name(ctx, plan_id):
    kw = dict(trials=3, push_sigma=0.2, plant="fast", seed=4)
    old = executions.execute_plan(ctx, plan_id, executions.ExecutionRequest(controller="feedback", **kw))
    new = executions.execute_plan(ctx, plan_id, executions.ExecutionRequest(controller="policy", **kw))
    assert old.controller == new.controller == old.summary.controller == "policy"
    assert old.parameters == new.parameters and old.parameters["controller"] == "policy"
    assert physics(old.trials) == physics(new.trials)
    assert executions.ExecutionRequest().controller == "policy"
    # an execute job queued before the rename, its parameters naming the old one, runs as the policy's
    req = executions.ExecutionRequest(controller="policy", **kw).model_dump(mode="json")
    job = ctx.store.jobs.create(kind=JobKind.EXECUTE, n_total=3,
                                parameters={"plan_id": plan_id, "request": {**req, "controller": "feedback"}})
    run_job(ctx, job.id)
    done = ctx.store.jobs.require(job.id)
    assert done.status == JobStatus.COMPLETED, done.message
    stored = executions.get_execution(ctx, done.result["execution_id"])
    assert stored.controller == "policy" and physics(stored.trials) == physics(new.trials)


def test_what_cannot_be_executed(ctx, trained):
    with pytest.raises(NotFound, match="no plan with id 99"):
        executions.execute_plan(ctx, 99, executions.ExecutionRequest())
    failed = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(6.5, 1.9), max_nodes=1, planner="rrt"))
    with pytest.raises(Conflict, match="has no steps to execute"):
        executions.execute_plan(ctx, failed.id, executions.ExecutionRequest())
    for bad in ({"trials": 1001}, {"push_sigma": -1}, {"mass_factor": 3}, {"controller": "pid"}, {"seed": -1}):
        with pytest.raises(ValidationError):
            executions.ExecutionRequest(**bad)


def test_trials_that_ended_before_their_first_step_are_drawn_and_animated(ctx, plan_id):
    # pushes of 2 ellipse units: about a third of the first pushes leave the box (below y = 1)
    req = executions.ExecutionRequest(trials=12, push_sigma=2.0, plant="fast", seed=2)
    ex = executions.execute_plan(ctx, plan_id, req)
    at_start = [i for i, t in enumerate(ex.trials) if not t.records]
    assert at_start, "no trial ended before its first step: the case is not reached"
    t = ex.trials[at_start[0]]
    assert t.reason.startswith("pushed to") and t.end_state is not None and not t.success
    assert executions.execution_figure(ctx, ex.id)[:8] == b"\x89PNG\r\n\x1a\n"  # was an IndexError
    gif = executions.execution_animation(ctx, ex.id, trial=at_start[0])  # was a ValueError
    assert gif[:6] in (b"GIF89a", b"GIF87a")


def test_a_long_execution_is_a_job_whose_trials_are_the_ones_run_in_the_request(ctx, plan_id):
    req = executions.ExecutionRequest(trials=6, push_sigma=0.3, plant="fast", seed=3)
    plan = plans.get_plan(ctx, plan_id)
    steps = executions.simulated_steps(plan, req)
    assert steps == 6 * (len(plan.steps) + 3)
    ctx.settings.sync_execution_steps = steps  # at the line: answered in the request
    now = executions.request_execution(ctx, plan_id, req)
    assert isinstance(now, executions.ExecutionView) and now.summary.trials == 6
    ctx.settings.sync_execution_steps = steps - 1  # past it: a job
    job = executions.request_execution(ctx, plan_id, req)
    assert isinstance(job, JobView) and job.kind == JobKind.EXECUTE and job.status == JobStatus.QUEUED
    assert job.n_total == 6 and ctx.store.executions.count(plan_id=plan_id) == 1  # nothing run yet
    run_job(ctx, job.id)
    done = ctx.store.jobs.require(job.id)
    assert done.status == JobStatus.COMPLETED and done.n_done == 6 and done.finished_at is not None
    ex = executions.get_execution(ctx, done.result["execution_id"])
    assert physics(ex.trials) == physics(now.trials)  # the same seeded trials
    assert ex.parameters == now.parameters
    counts = database.check_store(ctx).items[0]
    assert counts.ok and counts.checked == 1, counts  # the paper's job; an execute or train job has no rows


def test_an_execution_still_running_after_its_seconds_is_the_same_job_instead(ctx, plan_id, monkeypatch):
    """Steps are not time (2,000 steps of online-replan took 92 s): an execution answered in the request
    that runs past HOPPER_SYNC_EXECUTION_SECONDS stops after the trial under way, stores nothing, and is
    queued as the job a longer one would be, whose trials are the ones the request would have run. On a
    clock that ticks 10 s a reading, a 25 s bound stops it after its third trial."""
    import itertools

    req = executions.ExecutionRequest(trials=6, push_sigma=0.3, plant="fast", seed=3)
    assert executions.simulated_steps(plans.get_plan(ctx, plan_id), req) <= ctx.settings.sync_execution_steps
    ctx.settings.sync_execution_seconds = 25
    ticks = itertools.count(0, 10)
    monkeypatch.setattr(executions, "_clock", lambda: next(ticks))
    job = executions.request_execution(ctx, plan_id, req)
    assert isinstance(job, JobView) and job.kind == JobKind.EXECUTE and job.status == JobStatus.QUEUED
    assert job.n_total == 6 and next(ticks) == 40  # started at 0; trials 1-3 read 10, 20, 30 (past 25): stopped
    assert ctx.store.executions.count(plan_id=plan_id) == 0  # nothing stored of the part run
    assert ctx.store.jobs.require(job.id).parameters == {"plan_id": plan_id, "request": req.model_dump(mode="json")}
    in_time = executions.execute_plan(ctx, plan_id, req)  # the CLI's way: no bound
    run_job(ctx, job.id)
    done = ctx.store.jobs.require(job.id)
    assert done.status == JobStatus.COMPLETED
    assert physics(executions.get_execution(ctx, done.result["execution_id"]).trials) == physics(in_time.trials)
    ctx.settings.sync_execution_seconds = 10_000  # within its seconds: answered in the request
    assert isinstance(executions.request_execution(ctx, plan_id, req), executions.ExecutionView)



def _verified_funnels_of(store, policy_id: int, level: float = 0.8) -> list[tuple[float, float, float]]:
    """Funnels of a real verification (fast path, 200 states, a constant control) on a grid across the box, their
    level set to `level`; what the store holds of them."""
    import numpy as np

    from workers.funnels import verify_funnel

    control = lambda x_i, x_k: np.tile([0.3, 0.0, 0.0], (len(x_k), 1))
    for a in np.linspace(1, 6, 6):
        for b in np.linspace(1.1, 1.9, 3):
            r = verify_funnel(control, (float(a), float(b)), n=200, method="fast").as_dict()
            store.funnels.upsert(policy_id=policy_id, job_id=None, result={**r, "c_star": level})
    return store.funnels.levels(policy_id)


def test_a_stored_plans_request_maps_to_the_planner_configuration_its_replans_reuse(ctx, trained):
    pid = trained.policy_id
    held = _verified_funnels_of(ctx.store, pid)
    made = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=1, planner="sst",
                                                   objective="steps", margin=True, max_step_v=0.8, clearance=0.3,
                                                   funnels="verified", max_nodes=200))
    ctx.store.funnels.delete(pid, "policy")  # after the plan: its replans compose the funnels it was made on
    rec = ctx.store.plans.get(made.id)
    assert rec.result["verified_funnels"]["c_star"] == [0.8] * 18  # stored with the plan, each point's c*
    config = executions.replanning_config(ctx.store, rec)
    assert (config.planner, config.options.objective, config.options.margin) == ("sst", "steps", True)
    assert (config.max_step_v, config.clearance) == (0.8, 0.3)
    assert config.funnels.points == tuple((a, b) for a, b, _ in held) and config.funnels.levels == (0.8,) * 18
    assumed = ctx.store.plans.get(plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=1,
                                                                          max_nodes=50)).id)
    default = executions.replanning_config(ctx.store, assumed)
    assert (default.planner, default.funnels, default.max_step_v, default.clearance) == ("rrt-goal", None, None, None)
    # a plan stored before its funnels were kept with it: refused, saying why, once the policy has none
    old = ctx.store.plans.add(request=rec.request, policy_id=pid,
                              result={k: v for k, v in rec.result.items() if k != "verified_funnels"})
    with pytest.raises(Conflict, match=f"plan {old} was made on verified funnels.*policy {pid} has no verified"):
        executions.execute_plan(ctx, old, executions.ExecutionRequest(trials=1, plant="fast", controller="replan"))


def test_replans_of_a_plan_on_verified_funnels_compose_them(ctx, trained):
    _verified_funnels_of(ctx.store, trained.policy_id)
    made = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=1, planner="rrt-robust",
                                                   funnels="verified"))
    assert made.found
    rec, plan = executions.stored_plan(ctx.store, made.id)
    config = executions.replanning_config(ctx.store, rec)
    req = executions.ExecutionRequest(trials=1, plant="fast", controller="replan")
    executor = executions.executor_for(ctx.policies.get(rec.policy_id), config, rec.request, plan, req)
    assert executor.controller.following.planner.si.funnels == config.funnels  # before: the assumed funnels


def test_the_plant_carries_the_requested_mass_stiffness_and_leg_factors(ctx, plan_id):
    from workers.model import DEFAULT_PARAMS

    rec, plan = executions.stored_plan(ctx.store, plan_id)
    req = executions.ExecutionRequest(trials=1, plant="fast", mass_factor=1.1, stiffness_factor=0.8, leg_factor=1.05)
    executor = executions.executor_for(ctx.policies.get(rec.policy_id), executions.replanning_config(ctx.store, rec),
                                       rec.request, plan, req)
    p = DEFAULT_PARAMS
    want = (p.m * 1.1, p.k * 0.8, p.l0 * 1.05, p.g, p.eps, p.t_max)  # each factor on its own parameter
    for params in (executor.plant.params, executor.propagator.params):
        got = (params.m, params.k, params.l0, params.g, params.eps, params.t_max)
        assert got == want, f"the plant's (m, k, l0, g, eps, t_max) are {got}, not the model's x (1.1, 0.8, 1.05): {want}"
