"""Executions: a stored plan rolled out on a plant, against pushes and model error, many trials at
once; stored, so that a run can be inspected and compared later.

A short execution is answered in its request. One of more than settings.sync_execution_steps
simulated steps (trials x (the plan's steps + hold); 2000 by default, about 2 s on the reference
plant) is recorded as an `execute` job instead and run by the job runners like any other job:
progress per trial, cancel, and a runner's restart runs it again from its seed (the same trials). Its
driver is the runner's (service/runner/execute.py), built from stored_plan, executor_for and execution_row.
Steps are not time (2,000 steps of `online-replan` took 92 s: each apex solves Eqs. 5-7, each replan
plans), so an execution answered in its request is also bounded by settings.sync_execution_seconds:
one still running then is stopped after the trial under way and queued as the same job.
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace
from typing import Annotated, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, field_validator

from db.records import ExecutionRecord, JobKind
from db.store import Store
from service.planning.controllers import (CONTROLLER_ALIASES, CONTROLLERS, TERRAIN_CONTROLLERS, controller_name,
                                          make_controller)
from service.planning.execution import PLANTS, ExecutionSummary, Executor, Plant, Trial
from service.planning.planners import PlannerConfig
from service.planning.result import PlanResult
from service.planning.trials import failure_label, failures_described  # noqa: F401 (the adapters' labels of failures)
from service.provenance import provenance
from service.usecases.context import Context
from service.usecases.errors import Abandoned, Conflict, InvalidRequest, NotFound
from service.usecases.fields import Finite, Id, Page, PageQuery, Seed, Whole, view_of
from service.usecases.job_views import JobView
from service.usecases.plans import execution_advice
from service.usecases.robots import RobotName, require_robot, robot_id_of
from service.usecases.stored_plans import plan_robot, plan_terrain, replanning_config, stored_plan
from service.usecases.terrains import TerrainFilter, terrain_id_of
from service.usecases.terrain_executions import (TERRAIN_LAWS_HELP, AnyTrial, ControllerOptions, check_controller,
                                                 terrain_execution_figure, terrain_executor)
from workers.model.robot import PAPER, Robot

Factor = Annotated[Finite, Field(ge=0.5, le=2.0)]
#: The controllers' names, and after them the old ones still accepted (CONTROLLER_ALIASES: read as the new one).
#: The terrain laws (TERRAIN_CONTROLLERS) run a plan made on a terrain only (a flat plan's execution with one is a 422).
ControllerName = Literal["policy", "open-loop", "replan", "online", "online-replan", "online-adaptive",
                         "online-foothold", "nmpc", "policy-blind", "feedback"]
PlantName = Literal["reference", "fast"]
assert set(get_args(ControllerName)) == set(CONTROLLERS) | set(TERRAIN_CONTROLLERS) | set(CONTROLLER_ALIASES)
assert set(get_args(PlantName)) == set(PLANTS)
CONTROLLER_NAMES = list(CONTROLLERS)  # what the dashboard offers
TERRAIN_PLAN_CONTROLLER_NAMES = [*TERRAIN_CONTROLLERS, *CONTROLLERS]  # ... for a plan on a terrain: its laws first
ACCEPTED_CONTROLLER_NAMES = list(get_args(ControllerName))  # what a request (and the CLI) takes
PLANT_NAMES = list(get_args(PlantName))


class ExecutionRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot: RobotName | None = Field(None, description="the plan's robot (default: it); another robot is a 409 (a plan "
                                                      "is executed on the machine it was made for)")
    controller: ControllerName = Field("policy", description="a control law (named as POST /control's method and a "
                                       "funnels job's controller) and how it follows the plan. policy: the policy at "
                                       "the measured state (the paper's method); feedback: policy's old name, still "
                                       "accepted and stored as policy; open-loop: the planned controls replayed; "
                                       "replan: policy, and a new plan when the state leaves the funnel; online: Eqs. "
                                       "5-7 solved at every apex (V_k+1 <= 0.01 V_k where feasible, else the paper's "
                                       "bound, else the smallest V_k+1); online-replan: online, replanning as replan; "
                                       "online-adaptive: online on the plant's m and k estimated from the trial's "
                                       "steps so far" + TERRAIN_LAWS_HELP)
    controller_options: ControllerOptions | None = Field(None, description="the law's options: budget_ms (nmpc)")
    trials: Whole(ge=1, le=1000) = Field(50, description="seeded trials, each with its own pushes")
    push_sigma: Finite = Field(0.0, ge=0.0, le=2.0, description="push before every step, in ellipse units "
                               "(1: to the edge of a region of attraction)")
    mass_factor: Factor = Field(1.0, description="the plant's mass over the model's")
    stiffness_factor: Factor = Field(1.0, description="the plant's leg stiffness over the model's")
    leg_factor: Annotated[Finite, Field(ge=0.8, le=1.25)] = Field(1.0, description="the plant's leg length over the model's")
    hold: Whole(ge=0, le=50) = Field(3, description="steps on the goal's cycle after the plan (while V > 0.1)")
    seed: Seed = 0
    plant: PlantName = Field("reference", description="reference: the accurate path (solve_ivp); fast: the planner's model")

    @field_validator("controller")
    @classmethod
    def _one_vocabulary(cls, v):
        return v if v in TERRAIN_CONTROLLERS else controller_name(v)  # an old name read as its new one (stored jobs too)


#: An execution: its record without the row's own counts (in its summary) and its job, the summary and trials typed.
ExecutionView = view_of(ExecutionRecord, "ExecutionView", doc="An execution of a plan: its controller, parameters, "
                        "summary and (unless left out) every trial.", exclude=("n_trials", "success_rate", "job_id"),
                        summary=(ExecutionSummary, ...),
                        trials=(list[AnyTrial] | None, Field(None, description="every trial's steps (states, pushes, "
                                "controls, V; on a terrain each apex, foothold and the failure: tripped, missed, ...)")),
                        advice=(str | None, Field(None, description="what to know of an execution under pushes of "
                                                                    "a plan not made for them (the plan's advice), "
                                                                    "or none")))


def pushed_advice(plan_request: dict, parameters: dict) -> str | None:
    """The plan's advice against pushes (an sst plan of least energy without the margin), for an execution
    that pushes it (push_sigma > 0); else None."""
    return execution_advice(plan_request) if parameters.get("push_sigma") else None


def _view(store: Store, r: ExecutionRecord, *, include_trials: bool, plan_requests: dict | None = None):
    """The execution's view; plan_requests: plan id -> its request, read from the store when not there (and
    only for an execution under pushes: no other has advice)."""
    view = ExecutionView.model_validate(r if include_trials else replace(r, trials=None))
    if r.parameters.get("push_sigma"):
        plan_requests = {} if plan_requests is None else plan_requests
        if r.plan_id not in plan_requests:
            plan = store.plans.get(r.plan_id)
            plan_requests[r.plan_id] = (plan.request if plan is not None else None) or {}
        view.advice = pushed_advice(plan_requests[r.plan_id], r.parameters)
    return view


class ExecutionsQuery(PageQuery):
    robot: RobotName | None = Field(None, description="only this robot's executions (default: every robot's)")
    plan_id: Id | None = None
    terrain: TerrainFilter | None = Field(None, description="only the executions on this terrain, by id or name "
                                          "(flat: also those made without one)")


ExecutionsPage = Page[ExecutionView]


def _checked(ctx: Context, plan_id: int, req: ExecutionRequest):
    """The plan, its result and its planner configuration, once the request is within the limits."""
    limit = ctx.settings.max_execution_trials
    if req.trials > limit:
        raise InvalidRequest(f"the execution asks for {req.trials} trials; the limit is {limit} "
                             "(HOPPER_MAX_EXECUTION_TRIALS)")
    rec, plan = stored_plan(ctx.store, plan_id)
    if req.robot is not None:
        robot_id, robot = require_robot(ctx, req.robot)
        if robot_id != rec.robot_id:
            raise Conflict(f"plan {plan_id} was made for the robot {plan_robot(ctx.store, rec).name!r}, not "
                           f"{robot.name!r}: a plan is executed on its own robot (leave robot out, or plan for "
                           f"{robot.name!r})")
    check_controller(req.controller, rec, req.controller_options)
    return rec, plan, replanning_config(ctx.store, rec)



def simulated_steps(plan: PlanResult, req: ExecutionRequest) -> int:
    """The work an execution asks for, in steps simulated (the most: a trial may end sooner)."""
    return req.trials * (len(plan.steps) + req.hold)


def executor_for(policy, config: PlannerConfig, planned: dict, plan: PlanResult, req: ExecutionRequest,
                 robot: Robot = PAPER, terrain=None) -> Executor:
    """The plan's executor on the requested plant of the plan's `robot` (its model scaled by the request's factors,
    its box, its ellipse: the pushes' units), its replans made the way the plan was (`config`: replanning_config);
    on the plan's `terrain` (plan_terrain; None: flat ground) terrain_executions.terrain_executor."""
    if terrain is not None:
        return terrain_executor(policy, config, planned, plan, req, robot, terrain)
    controller = make_controller(req.controller, policy, planned["goal"], planner_config=config, robot=robot)
    return Executor(controller, plan, planned["start"], planned["goal"],
                    plant=Plant(req.plant, req.mass_factor, req.stiffness_factor, req.leg_factor, robot=robot),
                    push_sigma=req.push_sigma, hold=req.hold)


def execution_row(rec, policy, req: ExecutionRequest, summary: ExecutionSummary, trials: list[Trial]) -> dict:
    """The executions row of these trials."""
    return dict(plan_id=rec.id, robot_id=rec.robot_id, policy_id=policy.policy_id, controller=req.controller,
                n_trials=req.trials,
                success_rate=summary.success_rate, parameters=req.model_dump(mode="json"),
                summary=summary.model_dump(mode="json"), trials=[t.model_dump(mode="json") for t in trials])


#: The clock an execution in the request is timed by (a test hands in one that ticks).
_clock = time.monotonic


class _PastDeadline(Exception):
    """An execution in the request ran past settings.sync_execution_seconds (it is queued as a job instead)."""


def _execute(store: Store, policy, rec, plan: PlanResult, config: PlannerConfig, req: ExecutionRequest,
             stop: threading.Event | None = None, seconds: float | None = None) -> int:
    """Run the trials here and store the execution; its id. Abandoned (nothing stored) when `stop` is set
    between two trials; _PastDeadline (nothing stored) when a trial ends more than `seconds` after the first
    began."""
    started = _clock()

    def on_trial(done: int) -> None:
        if stop is not None and stop.is_set():
            raise Abandoned(f"the client went away after {done} of {req.trials} trials: stopped")
        if seconds is not None and done < req.trials and _clock() - started > seconds:
            raise _PastDeadline

    summary, trials = executor_for(policy, config, rec.request or {}, plan, req, plan_robot(store, rec),
                                   plan_terrain(store, rec)).run(req.trials, seed=req.seed, on_trial=on_trial)
    return store.executions.add(**execution_row(rec, policy, req, summary, trials))


def execute_plan(ctx: Context, plan_id: int, req: ExecutionRequest, *,
                 stop: threading.Event | None = None, seconds: float | None = None) -> ExecutionView:
    """Run the trials here, now, and store the execution (the CLI's way, and a short request's).
    stop: once set (the client went away), the trials stop after the one under way (Abandoned).
    seconds: the trials stop after the one that ends past it (_PastDeadline); none for the CLI."""
    rec, plan, config = _checked(ctx, plan_id, req)
    policy = ctx.policies.get(rec.policy_id)
    with ctx.gate.turn():  # computed like plans, a bounded number at once
        eid = _execute(ctx.store, policy, rec, plan, config, req, stop, seconds)
    return get_execution(ctx, eid)


def request_execution(ctx: Context, plan_id: int, req: ExecutionRequest, *,
                      stop: threading.Event | None = None) -> ExecutionView | JobView:
    """The REST API's way: a short execution is run in the request (its ExecutionView); a longer one
    is queued as an `execute` job for the runners (its JobView: poll GET /jobs/{id}, whose result
    names the execution when it is done). Longer is more than HOPPER_SYNC_EXECUTION_STEPS simulated
    steps, known before it runs, or still running after HOPPER_SYNC_EXECUTION_SECONDS: then its trials
    stop after the one under way, nothing is stored, and the job runs them again from their seed."""
    rec, plan, _ = _checked(ctx, plan_id, req)  # a plan whose replans cannot be made as it was is refused now
    if simulated_steps(plan, req) <= ctx.settings.sync_execution_steps:
        try:
            return execute_plan(ctx, plan_id, req, stop=stop, seconds=ctx.settings.sync_execution_seconds)
        except _PastDeadline:
            pass
    ctx.policies.get(rec.policy_id)  # a plan whose policy is gone fails now, not in the job
    job = ctx.store.jobs.create(kind=JobKind.EXECUTE, n_total=req.trials,
                                parameters={"plan_id": plan_id, "request": req.model_dump(mode="json")},
                                provenance=provenance(), robot_id=rec.robot_id)
    return JobView.model_validate(job)


def get_execution(ctx: Context, execution_id: int, *, include_trials: bool = True) -> ExecutionView:
    r = ctx.store.executions.get(execution_id)
    if r is None:
        raise NotFound(f"no execution with id {execution_id}")
    return _view(ctx.store, r, include_trials=include_trials)


def list_executions(ctx: Context, query: ExecutionsQuery = ExecutionsQuery()) -> ExecutionsPage:
    if query.plan_id is not None and ctx.store.plans.get(query.plan_id) is None:
        raise NotFound(f"no plan with id {query.plan_id}")
    robot_id, terrain_id = robot_id_of(ctx, query.robot), terrain_id_of(ctx, query.terrain)
    requests: dict = {}  # each plan read once
    items = [_view(ctx.store, r, include_trials=False, plan_requests=requests)
             for r in ctx.store.executions.list(plan_id=query.plan_id, limit=query.limit, offset=query.offset,
                                                robot_id=robot_id, terrain_id=terrain_id)]
    return ExecutionsPage.of(query, items, ctx.store.executions.count(plan_id=query.plan_id, robot_id=robot_id,
                                                                       terrain_id=terrain_id))


def execution_figure(ctx: Context, execution_id: int) -> bytes:
    """V per step against the funnel bound, the trials' apex states over the plan, V to the goal (PNG)."""
    from service.figures.execution_figure import execution_figure_png

    ex = get_execution(ctx, execution_id)
    rec, plan = stored_plan(ctx.store, ex.plan_id)
    robot = plan_robot(ctx.store, rec)
    plan = plan.model_copy(update={"tree": None})
    s = ex.summary
    title = (f"execution {ex.id} of plan {ex.plan_id}: {ex.controller}, {s.trials} trials, push sigma "
             f"{ex.parameters.get('push_sigma')}, plant {ex.parameters.get('plant')}: success {100 * s.success_rate:.1f} % "
             f"(after holding {100 * s.success_after_hold_rate:.1f} %)")

    on_terrain = terrain_execution_figure(ctx, ex, rec, plan, robot, title)
    if on_terrain is not None:
        return on_terrain

    def draw() -> bytes:
        with ctx.gate.turn():  # drawn a computing slot at a time, once per execution
            return execution_figure_png(plan, rec.request["start"], rec.request["goal"], ex.trials or [], title=title,
                                        robot=robot)

    return ctx.drawn.get(("execution", ex.id, ex.created_at), draw)


def execution_animation(ctx: Context, execution_id: int, trial: int = 0) -> bytes:
    """The hopper through one trial of the execution (GIF); on its plan's terrain, over that ground."""
    from service.figures.execution_figure import animation_gif
    from service.figures.terrain_animation import terrain_animation_gif

    ex = get_execution(ctx, execution_id)
    if not 0 <= trial < len(ex.trials or []):
        raise NotFound(f"execution {execution_id} has no trial {trial} (it has {len(ex.trials or [])})")
    p = ex.parameters
    rec, _ = stored_plan(ctx.store, ex.plan_id)
    terrain = plan_terrain(ctx.store, rec)
    plant = Plant(p.get("plant", "reference"), p.get("mass_factor", 1.0), p.get("stiffness_factor", 1.0),
                  p.get("leg_factor", 1.0), robot=plan_robot(ctx.store, rec))
    t = ex.trials[trial]
    title = (f"execution {ex.id}, trial {trial}: {ex.controller}, "
             f"{'reached the goal' if t.success else 'did not reach the goal'}")

    def draw() -> bytes:
        with ctx.gate.turn():
            if terrain is not None:
                return terrain_animation_gif(t, rec.request["start"], terrain, plant.params, title=title,
                                             robot=plant.robot)
            return animation_gif(t, rec.request["start"], plant.params, title=title, robot=plant.robot)

    return ctx.drawn.get(("animation", ex.id, ex.created_at, trial), draw)
