"""Plans: plan a gait transition (Algorithm 1 on a policy), verify it, log it, read it back."""

from __future__ import annotations

import threading
import time
from datetime import datetime
from typing import get_args

from pydantic import Field

from db.records import PlanRecord
from service.planning.planners import PlannerName, build_planner
from service.planning.result import PlanResult
from service.planning.termination import Termination
from service.planning.verify import Verification, verify_plan
from service.usecases.context import Context
from service.planning.space import StateValidity
from service.usecases.errors import InvalidRequest, NotFound
from service.usecases.robots import RobotName, require_robot, robot_by_id, robot_id_of
from service.usecases.terrains import TerrainFilter, terrain_id_of
from workers.model.robot import PAPER, PRESETS, Robot
from service.usecases.fields import Page, PageQuery, Pair, view_of
from service.usecases.gate import Turn
from service.usecases.terrain_plans import (TerrainPlanOutcome, checked_terrain, is_terrain_plan, make_terrain_plan,
                                           plan_terrain,
                                           terrain_outcome)
# the request models live in plan_requests.py; the front doors read them here, beside the flow they feed
from service.usecases.plan_requests import (_VALID, MAX_TIME_BUDGET_MS, STATE_RULE, TERRAIN_RULE,  # noqa: F401
                                            PlanFields, PlanRequest,
                                            RRTPlanRequest, SSTPlanRequest, apex_state, funnels_record,
                                            plan_configuration, plan_request, planner_config, valid_state)

class PlanOutcome(PlanResult):
    id: int
    robot_id: int | None = Field(None, description="the robot the plan was made for (GET /robots)")
    created_at: datetime | None = None
    verification: Verification | None = None
    request: dict | None = None
    tree_truncated: bool = Field(False, description="the stored tree holds only its first "
                                 "HOPPER_PLAN_TREE_MAX_NODES nodes (the answer to the request itself holds all)")
    advice: str | None = Field(None, description="what to know before executing the plan (an sst plan of least "
                               "energy was not made for pushes) or of a plan not found (its start or goal lies "
                               "within the planner's margin), or none")


#: Beside an sst plan of least energy: it hops as low as it may, with nothing kept from the edges.
NOT_FOR_PUSHES = ("made for the least energy, not for pushes: its apexes run as low and as near the box's edges as "
                  "the funnels allow, so a push can throw the hopper out. To execute it, plan again with "
                  "\"margin\": true (sst with rrt-robust's funnel rules) or with the rrt-robust planner.")


def margin_advice(si, found: bool, start, goal) -> str | None:
    """Why a planner that keeps a margin from the box's edges and the ground found nothing, when the start
    (or the goal, where the margin binds the last step too) lies inside that margin: none of its steps may
    land there, so the tree cannot leave such a start nor reach such a goal. None otherwise."""
    if found:
        return None
    where = [name for name, x, binds in (("start", start, True), ("goal", goal, not si.margin_spares_goal))
             if binds and si.validity(x) and not si.node_validity(x)]
    if not where:
        return None
    # REST's field names: the CLI shows them as its flags (cli.common.cli_advice)
    return (f"the {' and the '.join(where)} lie{'s' if len(where) == 1 else ''} within the margin this planner keeps "
            "from the box's edges and the ground (rrt-robust's, sst's with \"margin\": true, or the \"clearance\" "
            "asked for), where none of its steps may land: plan with a smaller \"clearance\" (0 keeps none) or with "
            "the rrt-goal planner")


def execution_advice(request: dict) -> str | None:
    """NOT_FOR_PUSHES for a request that made an sst plan of least energy without the margin; else None."""
    if request.get("planner") == "sst" and request.get("objective") in (None, "energy") and not request.get("margin"):
        return NOT_FOR_PUSHES
    return None


#: A logged plan in a listing: its record without the request and result, and where it went.
PlanSummary = view_of(PlanRecord, "PlanSummary", doc="A logged plan: its outcome, start, goal and planner.",
                      exclude=("request", "result", "start_xdot", "start_y", "goal_xdot", "goal_y"),
                      start=(Pair | None, Field(None, description="[xdot, y] (a terrain plan's: the last two of its "
                                                "start [X, xdot, Y])")),
                      goal=(Pair | None, None),
                      start_x=(float | None, Field(None, description="a terrain plan's start X (m); null on flat "
                                                   "ground")),
                      goal_x=(float | None, Field(None, description="a terrain plan's goal_x (m): its goal gait "
                                                  "reached beyond it; null when none")),
                      elapsed_ms=(float | None, Field(None, description="its planning time (ms), the plan's "
                                                      "elapsed_ms")))


class PlansQuery(PageQuery):
    robot: RobotName | None = Field(None, description="only this robot's plans (default: every robot's)")
    found: bool | None = None
    terrain: TerrainFilter | None = Field(None, description="only the plans on this terrain, by id or name (flat: "
                                          "also those made without one)")


PlansPage = Page[PlanSummary]


def anonymous_ceiling(req: PlanFields, settings) -> PlanFields:
    """A stranger's plan cut to HOPPER_ANONYMOUS_MAX_NODES and HOPPER_ANONYMOUS_TIME_BUDGET_MS: anonymous load
    cannot hold a computing slot for the largest budget (what was cut is what is stored and replanned)."""
    budget = req.time_budget_ms or settings.plan_time_budget_ms
    cut = {}
    if req.max_nodes > settings.anonymous_max_nodes:
        cut["max_nodes"] = settings.anonymous_max_nodes
    if budget > settings.anonymous_time_budget_ms:
        cut["time_budget_ms"] = settings.anonymous_time_budget_ms
    return req.model_copy(update=cut) if cut else req


def planning(ctx: Context, req: PlanFields | PlanRequest, *, received_at: float | None = None,
             anonymous: bool = False, stranger: bool = False, stop: threading.Event | None = None) -> Turn[PlanOutcome]:
    """A plan request as the API runs it: make_plan in its turn, waiting for a computing slot until its
    planning deadline (counted from `received_at`), and when none came by then, make_plan all the same (with
    no time left: time_budget_exceeded at the start, logged like any plan). A stranger's (access.is_stranger)
    is cut to the anonymous ceiling first."""
    req = req.root if isinstance(req, PlanRequest) else req
    if stranger:
        req = anonymous_ceiling(req, ctx.settings)
    deadline = ctx.plan_deadline(req.time_budget_ms, received_at)
    plan = lambda: make_plan(ctx, req, deadline=deadline, anonymous=anonymous, stop=stop)
    return Turn(plan, until=deadline, when_late=plan)


def check_states(req, robot: Robot, fields: tuple[str, ...] = ("start", "goal")) -> None:
    """InvalidRequest naming the field when a state of the request (its start and goal) is not a valid planning state
    of a stored robot (a preset's are checked by the request model itself)."""
    if robot.name in PRESETS:
        return
    for name in fields:
        why = StateValidity.for_robot(robot).explain(getattr(req, name))
        if why:
            raise InvalidRequest(f"{name}: {why}")


def make_plan(ctx: Context, req: PlanFields | PlanRequest, *, deadline: float | None = None,
              anonymous: bool = False, stop: threading.Event | None = None) -> PlanOutcome | TerrainPlanOutcome:
    """Plan with the policy, verify when asked, log the plan (its tree only when asked for, capped, and the
    verified funnels it planned on, which its executions' replans compose); never raises for a plan that was
    not found: that is a status.

    deadline: when planning stops (time.perf_counter()), so a request that waited for its turn to plan still
    answers within its budget: planning stops then, with status time_budget_exceeded and the closest node.
    Not given (the CLI, in-process callers: no request's arrival to count from), the budget counts from when the
    policy, the terrain and the kernels are loaded and planning is about to begin.
    anonymous: made without the token; the log keeps the newest HOPPER_PLAN_LOG_MAX of those.
    stop: once set (the client went away), planning ends as if its budget were spent."""
    req = req.root if isinstance(req, PlanRequest) else req  # a body as read, or its planner's request
    robot_id, robot = require_robot(ctx, req.robot)
    # from [X, xdot, Y] over the ground to the gait beyond goal_x (terrain_plans.py): the terrain checked first
    on_terrain = checked_terrain(ctx, req, robot) if req.terrain is not None else None
    check_states(req, robot, ("goal",) if on_terrain is not None else ("start", "goal"))
    policy = ctx.policies.get(req.policy_id, robot_id=robot_id, robot_name=robot.name)  # the robot's latest
    config = plan_configuration(ctx.store, req.model_dump(), policy.policy_id)
    if on_terrain is not None:
        return make_terrain_plan(ctx, req, config, policy, on_terrain, robot=robot, robot_id=robot_id,
                                 deadline=deadline, anonymous=anonymous, stop=stop, funnels_record=funnels_record,
                                 margin_advice=margin_advice)
    planner = build_planner(policy, config=config, robot=robot)  # its box, ground, ellipse, model and step
    deadline = ctx.plan_deadline(req.time_budget_ms) if deadline is None else deadline
    # The whole request runs in its turn: time-sliced with thirty others it would crawl past its budget.
    with ctx.gate.turn(until=deadline) as got_turn:
        left_ms = max(deadline - time.perf_counter(), 0.0) * 1000.0 if got_turn else 0.0
        result = planner.plan(req.start, req.goal, seed=req.seed, include_tree=req.include_tree,
                              termination=Termination(max_nodes=req.max_nodes, time_budget_ms=left_ms, stop=stop))
        verification = verify_plan(result, req.start, req.goal, robot=robot) if req.verify and result.found else None
    request = req.model_dump(mode="json")
    stored = result.stored(verification, ctx.settings.plan_tree_max_nodes)
    stored["advice"] = margin_advice(planner.si, result.found, req.start, req.goal)
    if config.funnels is not None:  # what its executions' replans compose, whatever the store holds later
        stored["verified_funnels"] = funnels_record(config.funnels)
    plan_id = ctx.store.plans.add(request=request, result=stored, policy_id=policy.policy_id, anonymous=anonymous,
                                  keep_anonymous=ctx.settings.plan_log_max,
                                  keep_anonymous_bytes=ctx.settings.plan_log_max_bytes, robot_id=robot_id)
    fields = {k: getattr(result, k) for k in PlanResult.model_fields}
    return PlanOutcome.model_construct(id=plan_id, robot_id=robot_id, created_at=None, verification=verification, request=request,
                                       advice=stored["advice"] or execution_advice(request), **fields)


def _outcome(rec: PlanRecord, *, include_tree: bool) -> PlanOutcome | TerrainPlanOutcome:
    if is_terrain_plan(rec):
        return terrain_outcome(rec, include_tree=include_tree)
    out = PlanOutcome.model_validate({**rec.result, "id": rec.id, "robot_id": rec.robot_id, "created_at": rec.created_at,
                                      "request": rec.request,
                                      "advice": rec.result.get("advice") or execution_advice(rec.request or {})})
    if not include_tree:
        out.tree = None
    return out


def get_plan(ctx: Context, plan_id: int, *, include_tree: bool = False) -> PlanOutcome | TerrainPlanOutcome:
    rec = ctx.store.plans.get(plan_id)
    if rec is None:
        raise NotFound(f"no plan with id {plan_id}")
    return _outcome(rec, include_tree=include_tree)


def list_plans(ctx: Context, query: PlansQuery = PlansQuery()) -> PlansPage:
    robot_id, terrain_id = robot_id_of(ctx, query.robot), terrain_id_of(ctx, query.terrain)
    recs = ctx.store.plans.list(limit=query.limit, offset=query.offset, found=query.found, robot_id=robot_id,
                                terrain_id=terrain_id)
    items = [PlanSummary.model_validate(r) for r in recs]
    return PlansPage.of(query, items, ctx.store.plans.count(found=query.found, robot_id=robot_id, terrain_id=terrain_id))


def plan_figure(ctx: Context, plan_id: int) -> bytes:
    """The plan drawn as the paper's Fig. 6/7 (PNG); drawn once per plan, a computing slot at a time."""
    from service.figures.plan_figure import plan_figure_png

    plan = get_plan(ctx, plan_id, include_tree=True)
    robot = robot_by_id(ctx, plan.robot_id)  # its box, ellipse and ground
    if isinstance(plan, TerrainPlanOutcome):  # X against height over its terrain (figures/terrain_plan_figure.py)
        from service.figures.terrain_plan_figure import terrain_plan_figure_png
        terrain = plan_terrain(ctx.store, ctx.store.plans.get(plan_id))

        def draw_on_terrain() -> bytes:
            with ctx.gate.turn():
                return terrain_plan_figure_png(plan, terrain, robot=robot)

        return ctx.drawn.get(("plan", plan.id, plan.created_at), draw_on_terrain)

    def draw() -> bytes:
        with ctx.gate.turn():
            return plan_figure_png(plan, robot=robot)

    return ctx.drawn.get(("plan", plan.id, plan.created_at), draw)


PLANNER_NAMES = list(get_args(PlannerName))


def plan_outcomes(ctx: Context, robot: str | None = None) -> dict[str, int]:
    """Logged plans (of the robot, when named) by outcome: found, no_path, time_budget_exceeded, invalid_start,
    invalid_goal."""
    return ctx.store.plans.by_status(robot_id=robot_id_of(ctx, robot))


def plane(robot: Robot = PAPER) -> dict:
    """What the pages draw the (xdot, y) plane of `robot` with: its planning box, its apex height limit (its leg
    length), its region-of-attraction ellipse's semi-axes and the goal region's scale."""
    from service.planning.goal import GOAL_V

    valid = StateValidity.for_robot(robot)
    d1, d2 = robot.lyapunov().deltas
    return {"robot": robot.name, "xdot": list(valid.box.xdot), "y": list(valid.box.y), "min_height": valid.min_height,
            "d_xdot": float(d1), "d_y": float(d2), "goal_v": GOAL_V}
