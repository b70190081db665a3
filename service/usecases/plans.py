"""Plans: plan a gait transition (Algorithm 1 on a policy), verify it, log it, read it back."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from db.records import PlanRecord
from service.planning.result import PlanResult, TreeNode
from service.planning.rrt import DEFAULT_PLANNER, PlannerConfig, RRTPlanner
from service.planning.space import StateValidity
from service.planning.termination import Termination
from service.planning.verify import Verification, verify_plan
from service.usecases.context import Context
from service.usecases.errors import NotFound
from service.usecases.fields import Id, Offset, Pair, Seed

#: The longest time budget a request may ask for (ms).
MAX_TIME_BUDGET_MS = 10_000.0
_VALID = StateValidity()


class PlanRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    start: Pair = Field(description="apex state (xdot m/s, y m) to start from", examples=[[2.0, 1.3]])
    goal: Pair = Field(description="apex state (xdot m/s, y m) to reach", examples=[[5.0, 1.3]])
    seed: Seed = 0
    max_nodes: int = Field(1000, ge=1, le=10_000, description="N_p: nodes the tree may grow (besides the start)")
    planner: Literal["rrt", "rrt-goal"] = Field(DEFAULT_PLANNER, description="rrt: Algorithm 1 as published; "
                                                "rrt-goal: with goal bias and the step onto the goal's cycle")
    time_budget_ms: float | None = Field(None, gt=0, le=MAX_TIME_BUDGET_MS,
                                         description="planning time before it answers time_budget_exceeded "
                                                     "(default HOPPER_PLAN_TIME_BUDGET_MS, 2 s)")
    max_step_v: float | None = Field(None, gt=0, le=100, description="reject steps that land at "
                                     "V(x_new; x_fixed) above this (default: keep every step, as the paper)")
    policy_id: Id | None = Field(None, description="the policy to plan with (default: the latest)")
    include_tree: bool = Field(False, description="return the tree (it is stored with every plan)")
    verify: bool = Field(False, description="re-simulate the plan with the accurate reference path")

    @field_validator("start", "goal")
    @classmethod
    def _valid_state(cls, v):
        why = _VALID.explain(v)
        if why:
            raise ValueError(why)
        return v


class PlanOutcome(PlanResult):
    id: int
    created_at: datetime | None = None
    verification: Verification | None = None
    request: dict | None = None


class PlanSummary(BaseModel):
    id: int
    created_at: datetime
    policy_id: int | None
    found: bool
    status: str
    n_steps: int
    start: Pair | None
    goal: Pair | None
    planner: str | None


class PlansQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")

    found: bool | None = None
    limit: int = Field(100, ge=1, le=1000)
    offset: Offset = 0


class PlansPage(BaseModel):
    total: int
    limit: int
    offset: int
    items: list[PlanSummary]


def make_plan(ctx: Context, req: PlanRequest) -> PlanOutcome:
    """Plan with the policy, verify when asked, log the plan (with its tree); never raises for a
    plan that was not found: that is a status."""
    policy = ctx.policies.get(req.policy_id)
    planner = RRTPlanner(policy, config=PlannerConfig(planner=req.planner, max_step_v=req.max_step_v))
    budget = req.time_budget_ms or ctx.settings.plan_time_budget_ms
    result = planner.plan(req.start, req.goal, seed=req.seed, include_tree=True,
                          termination=Termination(max_nodes=req.max_nodes, time_budget_ms=budget))
    verification = verify_plan(result, req.start, req.goal) if req.verify and result.found else None
    request = req.model_dump(mode="json")
    stored = {**result.model_dump(mode="json"), "verification": verification.model_dump(mode="json")
              if verification else None}
    plan_id = ctx.store.add_plan(request=request, result=stored, policy_id=policy.policy_id)
    out = PlanOutcome(id=plan_id, verification=verification, request=request, **result.model_dump())
    if not req.include_tree:
        out.tree = None
    return out


def _outcome(rec: PlanRecord, *, include_tree: bool) -> PlanOutcome:
    out = PlanOutcome.model_validate({**rec.result, "id": rec.id, "created_at": rec.created_at,
                                      "request": rec.request})
    if not include_tree:
        out.tree = None
    return out


def get_plan(ctx: Context, plan_id: int, *, include_tree: bool = False) -> PlanOutcome:
    rec = ctx.store.get_plan(plan_id)
    if rec is None:
        raise NotFound(f"no plan with id {plan_id}")
    return _outcome(rec, include_tree=include_tree)


def plan_tree(ctx: Context, plan_id: int) -> list[TreeNode]:
    return get_plan(ctx, plan_id, include_tree=True).tree or []


def list_plans(ctx: Context, query: PlansQuery = PlansQuery()) -> PlansPage:
    recs = ctx.store.list_plans(limit=query.limit, offset=query.offset, found=query.found)
    items = [PlanSummary(id=r.id, created_at=r.created_at, policy_id=r.policy_id, found=r.found, status=r.status,
                         n_steps=r.n_steps, start=r.request.get("start"), goal=r.request.get("goal"),
                         planner=r.request.get("planner")) for r in recs]
    return PlansPage(total=ctx.store.count_plans(found=query.found), limit=query.limit, offset=query.offset,
                     items=items)


def plan_figure(ctx: Context, plan_id: int) -> bytes:
    """The plan drawn as the paper's Fig. 6/7 (PNG)."""
    from service.planning.figure import plan_figure_png

    return plan_figure_png(get_plan(ctx, plan_id, include_tree=True))
