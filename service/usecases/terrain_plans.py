"""Plans on a terrain (issue 32): a plan request with "terrain" plans from the apex [X, xdot, Y] to the goal gait
[xdot, y] reached beyond "goal_x" (service/planning/terrain_planner.py), on the terrain named or sent
(service/usecases/terrains.py), which is stored with the plan (plans.terrain_id). Everything a request can get wrong
is refused before anything is stored: the terrain's segments, the start over a gap or not above the ground under it
by more than the leg, the start's relative state outside the planning box, the goal position behind the start."""

from __future__ import annotations

import functools
import threading
import time

from pydantic import Field

from service.planning.planners import PlannerConfig
from service.planning.space import StateValidity
from service.planning.termination import Termination
from service.planning.terrain_advice import unreached_advice
from service.planning.terrain_planner import TerrainPlanResult, build_terrain_planner
from service.planning.terrain_space import relative_start
from service.planning.terrain_steering import probe_start
from service.planning.terrain_verify import box_advice, verify_terrain_plan
from service.planning.verify import Verification
from service.usecases.context import Context
from service.usecases.errors import Conflict, InvalidRequest
from service.usecases.terrains import check_terrain_start, resolve_terrain, terrain_of
from workers.kernels import compile_terrain_kernels
from workers.model.robot import Robot


class TerrainPlanOutcome(TerrainPlanResult):
    """A plan on a terrain as the service answers and stores it (PlanOutcome's fields, the terrain's steps)."""

    id: int
    robot_id: int | None = Field(None, description="the robot the plan was made for (GET /robots)")
    created_at: object = None
    verification: Verification | None = None
    request: dict | None = None
    tree_truncated: bool = False
    advice: str | None = None
    terrain_id: int | None = Field(None, description="the stored terrain it was planned on (GET /terrains/{id})")


def relative_start_state(terrain, start, robot: Robot) -> tuple[float, float]:
    """The start's (xdot, Y - h(X)); InvalidRequest when it is not a valid planning state of the robot."""
    X, xdot, Y = (float(v) for v in start)
    rel = (xdot, Y - float(terrain.height_at(X)))
    why = StateValidity.for_robot(robot).explain(rel)
    if why:
        raise InvalidRequest(f"start: relative to the ground under it, {why}")
    return rel


def checked_terrain(ctx: Context, req, robot: Robot):
    """The request's terrain, how to store it and the start's relative state, once every check passed
    (InvalidRequest or NotFound naming what is wrong otherwise; nothing stored). Before the policy is looked up: a
    request wrong in itself is refused as such."""
    terrain, store_terrain = resolve_terrain(ctx, req.terrain)
    check_terrain_start(terrain, req.start, req.goal_x, l0=robot.params.l0)
    return terrain, store_terrain, relative_start_state(terrain, req.start, robot)


#: Once a process: a later call is 0.2 ms of every terrain plan, for kernels already loaded.
_terrain_kernels = functools.cache(compile_terrain_kernels)


def make_terrain_plan(ctx: Context, req, config: PlannerConfig, policy, checked, *, robot: Robot, robot_id: int,
                      deadline: float | None, anonymous: bool = False, stop: threading.Event | None = None,
                      funnels_record=None, margin_advice=None) -> TerrainPlanOutcome:
    """plans.make_plan's flow on the request's terrain (`checked`: checked_terrain's): plan, verify when asked (the
    reference path's TerrainPropagator), store the terrain (once) and the plan naming it."""
    terrain, store_terrain, rel = checked
    _terrain_kernels()  # loaded (or compiled, on a fresh install) before the planner's clock starts
    planner = build_terrain_planner(policy, config, terrain, goal_x=req.goal_x, robot=robot)
    deadline = ctx.plan_deadline(req.time_budget_ms) if deadline is None else deadline  # (plans.make_plan's doc)
    with ctx.gate.turn(until=deadline) as got_turn:
        left_ms = max(deadline - time.perf_counter(), 0.0) * 1000.0 if got_turn else 0.0
        result = planner.plan(req.start, req.goal, seed=req.seed, include_tree=req.include_tree,
                              termination=Termination(max_nodes=req.max_nodes, time_budget_ms=left_ms, stop=stop))
        verification = (verify_terrain_plan(result, req.start, req.goal, terrain, goal_x=req.goal_x, robot=robot)
                        if req.verify and result.found else None)
    request = req.model_dump(mode="json")
    stored = result.stored(verification, ctx.settings.plan_tree_max_nodes)
    margin = margin_advice(planner.si, result.found, rel, req.goal) if margin_advice else None
    # a tree that never left its start: why (the ground, or every control, or the policy's)
    stuck = planner.blocked or (probe_start(planner.si, planner.task, req.start, (robot.p_c_max, robot.p_r_max))
                                if not (result.found or margin) and result.tree_size <= 1
                                and result.status != "invalid_start" else None)
    unreached = (unreached_advice(planner, result, req.goal, (robot.p_c_max, robot.p_r_max))
                 if not (stuck or margin) else None)  # a tree that left its start but found no path: why
    stored["advice"] = stuck or margin or unreached or box_advice(verification)
    if config.funnels is not None and funnels_record is not None:
        stored["verified_funnels"] = funnels_record(config.funnels)
    row = store_terrain()
    terrain_id = stored["terrain_id"] = row.id
    # the row's name: inline segments a named terrain (a preset, one added with a name) holds are that terrain
    stored["terrain"] = row.name or None
    plan_id = ctx.store.plans.add(request=request, result=stored, policy_id=policy.policy_id, anonymous=anonymous,
                                  keep_anonymous=ctx.settings.plan_log_max,
                                  keep_anonymous_bytes=ctx.settings.plan_log_max_bytes, robot_id=robot_id,
                                  terrain_id=terrain_id)
    fields = {k: getattr(result, k) for k in TerrainPlanResult.model_fields} | {"terrain": stored["terrain"]}
    return TerrainPlanOutcome.model_construct(id=plan_id, robot_id=robot_id, created_at=None, verification=verification, request=request,
                                              advice=stored["advice"], terrain_id=terrain_id,
                                              tree_truncated=stored["tree_truncated"], **fields)


def terrain_outcome(rec, *, include_tree: bool) -> TerrainPlanOutcome:
    """A stored terrain plan read back."""
    out = TerrainPlanOutcome.model_validate({**rec.result, "id": rec.id, "robot_id": rec.robot_id, "created_at": rec.created_at,
                                             "request": rec.request, "terrain_id": rec.terrain_id})
    if not include_tree:
        out.tree = None
    return out


def is_terrain_plan(rec) -> bool:
    return rec.terrain_id is not None or (rec.request or {}).get("terrain") is not None


def plan_terrain(store, rec):
    """The Terrain (workers.model.terrain) a stored plan was made on; None for a flat-ground plan."""
    if not is_terrain_plan(rec):
        return None
    t = store.terrains.get_id(rec.terrain_id)
    if t is None:
        raise Conflict(f"plan {rec.id} was made on the terrain {rec.terrain_id}, which is no longer stored")
    return terrain_of(t.segments, name=t.name or "")


__all__ = ["TerrainPlanOutcome", "checked_terrain", "is_terrain_plan", "make_terrain_plan", "plan_terrain", "relative_start", "terrain_outcome"]
