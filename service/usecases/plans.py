"""Plans: plan a gait transition (Algorithm 1 on a policy), verify it, log it, read it back."""

from __future__ import annotations

import threading
import time
from dataclasses import replace
from datetime import datetime
from typing import Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, field_validator

from db.records import PlanRecord
from service.planning.result import PlanResult, TreeNode
from service.planning.rrt import DEFAULT_PLANNER, PlannerConfig, PlannerName, build_planner
from service.planning.space import StateValidity, VerifiedFunnels
from service.planning.termination import Termination
from service.planning.verify import Verification, verify_plan
from service.usecases.context import Context
from service.usecases.errors import Conflict, NotFound
from service.usecases.fields import Finite, Flag, JsonId, Page, PageQuery, Pair, Seed, Whole, state_in, view_of

#: The longest time budget a request may ask for (ms).
MAX_TIME_BUDGET_MS = 10_000.0
_VALID = StateValidity()


def apex_state(what: str):
    """A request field holding a valid planning state (its bounds in the schema); check it with valid_state."""
    return state_in(_VALID.box, _VALID.min_height, what)


def valid_state(v):
    """A field validator's body: the state, or ValueError saying why it is not a valid planning state."""
    why = _VALID.explain(v)
    if why:
        raise ValueError(why)
    return v


Start = apex_state("apex state (xdot m/s, y m) to start from")
Goal = apex_state("apex state (xdot m/s, y m) to reach")


class PlanRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    start: Start = Field(examples=[[2.0, 1.3]])
    goal: Goal = Field(examples=[[5.0, 1.3]])
    seed: Seed = 0
    max_nodes: Whole(ge=1, le=10_000) = Field(1000, description="N_p: nodes the tree may grow (besides the start)")
    planner: PlannerName = Field(DEFAULT_PLANNER, description="rrt: Algorithm 1 as published; rrt-goal: with goal "
                                 "bias and the step onto the goal's cycle; rrt-robust: rrt-goal composing funnels with "
                                 "margin for pushes (for plans that are executed); sst: anytime, near-optimal in "
                                 "`objective`, improving until the time budget")
    time_budget_ms: Finite | None = Field(None, gt=0, le=MAX_TIME_BUDGET_MS,
                                         description="planning time before it answers time_budget_exceeded "
                                                     "(default HOPPER_PLAN_TIME_BUDGET_MS, 2 s)")
    max_step_v: Finite | None = Field(None, gt=0, le=100, description="reject steps that land at "
                                     "V(x_new; x_fixed) above this (default: keep every step, as the paper)")
    policy_id: JsonId | None = Field(None, description="the policy to plan with (default: the latest)")
    include_tree: Flag = Field(False, description="return the tree, and store it with the plan (at most "
                               "HOPPER_PLAN_TREE_MAX_NODES nodes, the first ones grown: a tree itself)")
    verify: Flag = Field(False, description="re-simulate the plan with the accurate reference path")
    clearance: Finite | None = Field(None, ge=0, le=3, description="ellipse units every apex state of the plan keeps "
                                  "from the box's edges and the ground (default: rrt-robust 0.9, the others 0); "
                                  "against pushes of sigma, about 2.3 sigma leaves 1 % per step")
    objective: Literal["energy", "steps"] | None = Field(None, description="sst only (409 with another planner): "
                                                        "what the plan minimises, its mechanical energy (the default) "
                                                        "or its steps")
    margin: Flag = Field(False, description="sst only (409 with another planner): rrt-robust's funnel rules too "
                         "(nodes at half the region, 0.9 ellipse units inside the valid states, ending on the goal's "
                         "cycle), for plans to execute")
    funnels: Literal["assumed", "verified"] = Field(
        "assumed", description="assumed: every fixed point's funnel is V <= c = 1 (the paper); verified: V <= c* "
        "verified for the policy (GET /policies/{id}/funnels), each step's fixed point placed and the goal's "
        "funnel tested against it")

    @field_validator("start", "goal")
    @classmethod
    def _valid_state(cls, v):
        return valid_state(v)


class PlanOutcome(PlanResult):
    id: int
    created_at: datetime | None = None
    verification: Verification | None = None
    request: dict | None = None
    tree_truncated: bool = Field(False, description="the stored tree holds only its first "
                                 "HOPPER_PLAN_TREE_MAX_NODES nodes (the answer to the request itself holds all)")
    advice: str | None = Field(None, description="what to know before executing the plan (an sst plan of least "
                               "energy was not made for pushes), or none")


#: Beside an sst plan of least energy: it hops as low as it may, with nothing kept from the edges.
NOT_FOR_PUSHES = ("made for the least energy, not for pushes: its apexes run as low and as near the box's edges as "
                  "the funnels allow, so a push can throw the hopper out. To execute it, plan again with "
                  "\"margin\": true (sst with rrt-robust's funnel rules) or with the rrt-robust planner.")


def execution_advice(request: dict) -> str | None:
    """NOT_FOR_PUSHES for a request that made an sst plan of least energy without the margin; else None."""
    if request.get("planner") == "sst" and request.get("objective") in (None, "energy") and not request.get("margin"):
        return NOT_FOR_PUSHES
    return None


#: A logged plan in a listing: its record without the request and result, and where it went.
PlanSummary = view_of(PlanRecord, "PlanSummary", doc="A logged plan: its outcome, start, goal and planner.",
                      exclude=("request", "result", "start_xdot", "start_y", "goal_xdot", "goal_y"),
                      start=(Pair | None, None), goal=(Pair | None, None))


class PlansQuery(PageQuery):
    found: bool | None = None


PlansPage = Page[PlanSummary]


#: The share of a request's time budget planning may use; the rest is for logging and answering.
PLANNING_SHARE = 0.9


def planning_deadline(ctx: Context, req: PlanRequest, received_at: float | None = None) -> float:
    """When planning must stop (time.perf_counter()): PLANNING_SHARE of the request's time budget after
    it arrived, the rest kept for logging and answering."""
    budget_ms = req.time_budget_ms or ctx.settings.plan_time_budget_ms
    return (received_at or time.perf_counter()) + PLANNING_SHARE * budget_ms / 1000.0


def verified_funnels(ctx: Context, policy_id: int | None) -> VerifiedFunnels:
    """The policy's verified funnels, for the planner; Conflict (with what to run) when it has none."""
    levels = ctx.store.funnels.levels(policy_id) if policy_id is not None else []
    if not levels:
        raise Conflict(f"policy {policy_id} has no verified funnels: run `hopper validate --funnels --policy "
                       f"{policy_id}` (or POST /jobs/funnels), or plan with \"funnels\": \"assumed\"")
    return VerifiedFunnels(points=tuple((a, b) for a, b, _ in levels), levels=tuple(c for _, _, c in levels))


def make_plan(ctx: Context, req: PlanRequest, *, received_at: float | None = None,
              anonymous: bool = False, stop: threading.Event | None = None) -> PlanOutcome:
    """Plan with the policy, verify when asked, log the plan (its tree only when asked for, capped);
    never raises for a plan that was not found: that is a status.

    The time budget counts from `received_at` (time.perf_counter() when the request arrived), so a
    request that waited for its turn to plan still answers within it: planning stops at
    PLANNING_SHARE of the budget, with status time_budget_exceeded and the closest node.
    anonymous: made without the token; the log keeps the newest HOPPER_PLAN_LOG_MAX of those.
    stop: once set (the client went away), planning ends as if its budget were spent."""
    try:
        config = PlannerConfig(planner=req.planner, max_step_v=req.max_step_v, clearance=req.clearance,
                               objective=req.objective, margin=req.margin)
    except ValueError as exc:  # a rule between fields the schema cannot state: a conflict with the planner chosen
        raise Conflict(str(exc)) from None
    deadline = planning_deadline(ctx, req, received_at)
    policy = ctx.policies.get(req.policy_id)
    if req.funnels == "verified":
        config = replace(config, funnels=verified_funnels(ctx, policy.policy_id))
    planner = build_planner(policy, config=config)
    # The whole request runs in its turn: time-sliced with thirty others it would crawl past its budget.
    got_turn = ctx.planning.acquire(timeout=max(deadline - time.perf_counter(), 0.0))
    try:
        left_ms = max(deadline - time.perf_counter(), 0.0) * 1000.0 if got_turn else 0.0
        result = planner.plan(req.start, req.goal, seed=req.seed, include_tree=req.include_tree,
                              termination=Termination(max_nodes=req.max_nodes, time_budget_ms=left_ms, stop=stop))
        verification = verify_plan(result, req.start, req.goal) if req.verify and result.found else None
    finally:
        if got_turn:
            ctx.planning.release()
    request = req.model_dump(mode="json")
    stored = result.model_dump(mode="json", exclude={"tree"})
    cap = ctx.settings.plan_tree_max_nodes
    # a prefix of the nodes in the order they were grown is a tree (every parent comes before its children)
    stored["tree"] = [n.model_dump(mode="json") for n in result.tree[:cap]] if result.tree else None
    stored["tree_truncated"] = bool(result.tree) and len(result.tree) > cap
    stored["verification"] = verification.model_dump(mode="json") if verification else None
    plan_id = ctx.store.plans.add(request=request, result=stored, policy_id=policy.policy_id, anonymous=anonymous,
                                  keep_anonymous=ctx.settings.plan_log_max,
                                  keep_anonymous_bytes=ctx.settings.plan_log_max_bytes)
    fields = {k: getattr(result, k) for k in PlanResult.model_fields}
    return PlanOutcome.model_construct(id=plan_id, created_at=None, verification=verification, request=request,
                                       advice=execution_advice(request), **fields)


def _outcome(rec: PlanRecord, *, include_tree: bool) -> PlanOutcome:
    out = PlanOutcome.model_validate({**rec.result, "id": rec.id, "created_at": rec.created_at,
                                      "request": rec.request, "advice": execution_advice(rec.request or {})})
    if not include_tree:
        out.tree = None
    return out


def get_plan(ctx: Context, plan_id: int, *, include_tree: bool = False) -> PlanOutcome:
    rec = ctx.store.plans.get(plan_id)
    if rec is None:
        raise NotFound(f"no plan with id {plan_id}")
    return _outcome(rec, include_tree=include_tree)


def plan_tree(ctx: Context, plan_id: int) -> list[TreeNode]:
    return get_plan(ctx, plan_id, include_tree=True).tree or []


def list_plans(ctx: Context, query: PlansQuery = PlansQuery()) -> PlansPage:
    recs = ctx.store.plans.list(limit=query.limit, offset=query.offset, found=query.found)
    items = [PlanSummary.model_validate(r) for r in recs]
    return PlansPage.of(query, items, ctx.store.plans.count(found=query.found))


def plan_figure(ctx: Context, plan_id: int) -> bytes:
    """The plan drawn as the paper's Fig. 6/7 (PNG); drawn once per plan, a computing slot at a time."""
    from service.figures.plan_figure import plan_figure_png

    plan = get_plan(ctx, plan_id, include_tree=True)

    def draw() -> bytes:
        with ctx.planning:
            return plan_figure_png(plan)

    return ctx.drawn.get(("plan", plan.id, plan.created_at), draw)


PLANNER_NAMES = list(get_args(PlannerName))


def plan_outcomes(ctx: Context) -> dict[str, int]:
    """Logged plans by outcome: found, no_path, time_budget_exceeded, invalid_start, invalid_goal."""
    return ctx.store.plans.by_status()


def plane() -> dict:
    """What the pages draw the (xdot, y) plane with: the planning box, the apex height limit, the
    region-of-attraction ellipse's semi-axes and the goal region's scale."""
    from service.planning.goal import GOAL_V
    from workers.model import OrbitalLyapunov

    d1, d2 = OrbitalLyapunov().deltas
    return {"xdot": list(_VALID.box.xdot), "y": list(_VALID.box.y), "min_height": _VALID.min_height,
            "d_xdot": float(d1), "d_y": float(d2), "goal_v": GOAL_V}
