"""Executions of a plan made on a terrain (issue 32), the execution use case's (executions.py) terrain parts: the
plan's trials run on its terrain (service/planning/terrain_execution.py: the plant on the ground, the start apex
(X, xdot, Y), success the goal gait beyond the request's goal_x; a trip or a miss ends a trial with that reason),
the terrain laws (online-foothold, nmpc) for such a plan only, its trials read back with their terrain fields and
drawn over the ground (service/figures/terrain_plan_figure.py) and animated over it
(service/figures/terrain_animation.py)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from service.planning.controllers import (
    CONTROLLERS,
    TERRAIN_CONTROLLERS,
    make_terrain_controller,
)
from service.planning.execution import Executor, Plant, Trial
from service.planning.terrain_execution import TerrainTrial
from service.usecases.errors import InvalidRequest
from service.usecases.fields import Finite
from service.usecases.terrain_plans import is_terrain_plan, plan_terrain

#: A stored trial read back: a terrain plan's first (a flat trial lacks their required start_x and apex).
AnyTrial = Annotated[TerrainTrial | Trial, Field(union_mode="left_to_right")]

TERRAIN_LAWS_HELP = ("; for a plan made on a terrain only: online-foothold (Eqs. 5-7 with the next touchdown on "
                     "ground, a margin from its edges, one step of preview), nmpc (a two-step nonlinear MPC) and policy-blind (the "
                     "policy measuring the apex over its last foothold: the paper's method, terrain-blind)")


class ControllerOptions(BaseModel):
    """Options of the chosen controller's law; stored with the execution."""

    model_config = ConfigDict(extra="forbid")
    # below 0.5 ms the NMPC weighs too few pairs to be the law measured; above 100 ms an execution of 1000 trials
    # of 200 steps would take days
    budget_ms: Annotated[Finite, Field(ge=0.5, le=100.0)] | None = Field(
        None, description="nmpc only: its time per decision in ms (default 2), 0.5 to 100")


def check_controller(controller: str, rec, options: ControllerOptions | None = None) -> None:
    """InvalidRequest for a terrain law asked of a flat-ground plan (it sees a terrain the plan has not), or an
    option its law does not have."""
    if controller in TERRAIN_CONTROLLERS and not is_terrain_plan(rec):
        raise InvalidRequest(f"controller: {controller!r} sees the terrain: it executes a plan made on a terrain "
                             f"(plan {rec.id} is a flat-ground plan; plan with \"terrain\", or choose one of "
                             f"{', '.join(CONTROLLERS)})")
    if options is not None and options.budget_ms is not None and controller != "nmpc":
        raise InvalidRequest(f"controller_options.budget_ms: the time per decision of nmpc only, not of "
                             f"{controller!r}")


def terrain_executor(policy, config, planned: dict, plan, req, robot, terrain) -> Executor:
    """The executor of a plan made on `terrain` (planned: its request: the start apex, the goal, goal_x); any
    controller, the terrain-blind ones measuring (xdot, Y - h) of their last foothold."""
    opts = req.controller_options
    law_options = {"budget_ms": opts.budget_ms} if opts is not None and opts.budget_ms is not None else {}
    controller = make_terrain_controller(req.controller, policy, planned["goal"], terrain, planner_config=config,
                                         robot=robot, **law_options)
    plant = Plant(req.plant, req.mass_factor, req.stiffness_factor, req.leg_factor, robot=robot, terrain=terrain)
    return Executor(controller, plan, planned["start"], planned["goal"], plant=plant, push_sigma=req.push_sigma,
                    hold=req.hold, goal_x=planned.get("goal_x"))


def terrain_execution_figure(ctx, ex, rec, plan, robot, title: str) -> bytes | None:
    """The execution's trials over its plan's terrain (PNG), drawn once; None for a flat plan's."""
    terrain = plan_terrain(ctx.store, rec)
    if terrain is None:
        return None
    from service.figures.terrain_plan_figure import terrain_execution_figure_png

    def draw() -> bytes:
        with ctx.gate.turn():
            return terrain_execution_figure_png(plan, terrain, ex.trials or [], title=title, robot=robot)

    return ctx.drawn.get(("execution", ex.id, ex.created_at), draw)
