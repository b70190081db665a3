"""A stored plan read back to execute it (executions.py, the execute job's runner): its record and result (a terrain
plan's steps when it was made on one), the robot and the terrain it was made for, its planner configuration."""

from __future__ import annotations

from db.store import Store
from service.planning.planners import PlannerConfig
from service.planning.result import PlanResult
from service.planning.terrain_planner import TerrainPlanResult
from service.usecases.errors import Conflict, NotFound
from service.usecases.plan_requests import plan_configuration
from service.usecases.terrain_plans import is_terrain_plan, plan_terrain  # noqa: F401 (read here with the others)
from workers.model.robot import Robot


def plan_result(rec) -> PlanResult:
    """A stored plan's result, its steps a terrain plan's (apex, foothold) when it was made on one."""
    return (TerrainPlanResult if is_terrain_plan(rec) else PlanResult).model_validate(rec.result)


def stored_plan(store: Store, plan_id: int):
    rec = store.plans.get(plan_id)
    if rec is None:
        raise NotFound(f"no plan with id {plan_id}")
    plan = plan_result(rec)
    if not plan.found or not plan.steps:
        raise Conflict(f"plan {plan_id} has no steps to execute ({plan.status})")
    return rec, plan


def plan_robot(store: Store, rec) -> Robot:
    """The robot a stored plan was made for."""
    from workers.jobspec import stored_robot

    return stored_robot(store, rec.robot_id)


def replanning_config(store: Store, rec) -> PlannerConfig:
    """The planner configuration a stored plan was made with (its request, and the verified funnels stored with
    it), which the replans of its executions reuse; Conflict when it cannot be had (module plan_requests)."""
    return plan_configuration(store, rec.request or {}, rec.policy_id, plan_id=rec.id,
                              stored_funnels=(rec.result or {}).get("verified_funnels"))
