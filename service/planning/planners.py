"""The planners by name: one registry (PLANNERS), from which PlannerName is derived, each entry with its
options' typed model and the margin its nodes keep; PlannerConfig is what a request chooses, and
build_planner the one place a name becomes a planner over its space (as workers/model/propagator.py
turns a method's name into a propagator). A planner added later is an entry here and a class or a
composition beside rrt.py and sst.py."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Literal

from pydantic import BaseModel, ConfigDict, Field

from service.planning.goal import GOAL_V
from service.planning.objective import DEFAULT_OBJECTIVE, OBJECTIVES, ObjectiveName
from service.planning.planner import Planner
from service.planning.rrt import ROBUST_MARGIN, rrt, rrt_goal, rrt_robust
from service.planning.sampling import PolicyControlSampler
from service.planning.space import (AssumedFunnels, PlanningBox, SpaceInformation, StateValidity,
                                    VerifiedFunnels)
from service.planning.sst import sst
from workers.model import HopperParams, OrbitalLyapunov, StatePropagator, make_propagator
from workers.model.robot import PAPER, Robot, map_state


class NoOptions(BaseModel):
    """A planner that takes no options of its own (the rrt family: its composition is its name)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class SSTOptions(NoOptions):
    objective: ObjectiveName = Field(DEFAULT_OBJECTIVE, description="what the plan minimises: its mechanical "
                                     "energy or its steps")
    margin: bool = Field(False, description="rrt-robust's funnel rules too (nodes at half the region, "
                         f"{ROBUST_MARGIN} ellipse units inside the valid states, ending on the goal's cycle), for "
                         "plans to execute")


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner: make(si, goal_v, options) builds it over a space that already has its margin;
    margin(options): the ellipse units its nodes keep inside the valid states (0: none)."""

    make: Callable[[SpaceInformation, float, BaseModel], Planner]
    options: type[NoOptions]
    summary: str
    margin: Callable[[BaseModel], float] = lambda options: 0.0


PLANNERS: dict[str, PlannerSpec] = {
    "rrt": PlannerSpec(lambda si, goal_v, o: rrt(si, goal_v), NoOptions, "Algorithm 1 as published"),
    "rrt-goal": PlannerSpec(lambda si, goal_v, o: rrt_goal(si, goal_v), NoOptions,
                            "with goal bias and the step onto the goal's cycle"),
    "rrt-robust": PlannerSpec(lambda si, goal_v, o: rrt_robust(si, goal_v), NoOptions,
                              "rrt-goal composing funnels with margin for pushes (for plans that are executed)",
                              margin=lambda o: ROBUST_MARGIN),
    "sst": PlannerSpec(lambda si, goal_v, o: sst(si, goal_v, objective=OBJECTIVES[o.objective], margin=o.margin),
                       SSTOptions, "anytime, near-optimal in `objective`, improving until the time budget",
                       margin=lambda o: ROBUST_MARGIN if o.margin else 0.0),
}
DEFAULT_PLANNER = "rrt-goal"
#: The planner names, for request models and flags.
PlannerName = Literal[tuple(PLANNERS)]  # type: ignore[valid-type]


def planners_taking(options: type[NoOptions]) -> tuple[str, ...]:
    """The names of the planners whose options are `options` (exactly that model)."""
    return tuple(name for name, spec in PLANNERS.items() if spec.options is options)


@dataclass(frozen=True)
class PlannerConfig:
    """What a request chooses of a planner: which one and its options (None: its defaults), and the space's
    limits."""

    planner: str = DEFAULT_PLANNER
    box: PlanningBox | None = None  # None: the robot's planning box (the paper's: DEFAULT_BOX)
    goal_v: float = GOAL_V
    min_height: float | None = None  # reject apex heights <= this (default the robot's l0)
    max_step_v: float | None = None  # reject an edge whose x_new lands at V(x_new; x_fixed) above this
    funnels: VerifiedFunnels | None = None  # the policy's verified levels c*; None: the assumed c
    # ellipse units every node keeps from the box's edges and the ground (rrt-robust: ROBUST_MARGIN): a push of
    # sigma at every apex leaves the valid states from a node at margin d with probability about P(N(0,1) > d / sigma)
    clearance: float | None = None
    options: NoOptions | None = None

    def __post_init__(self) -> None:
        spec = PLANNERS.get(self.planner)
        if spec is None:
            raise ValueError(f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}")
        if self.options is None:
            object.__setattr__(self, "options", spec.options())
        elif type(self.options) is not spec.options:
            raise ValueError(f"{type(self.options).__name__} are not the options of the {self.planner} planner "
                             f"({spec.options.__name__})")


def space_of(policy, config: PlannerConfig, *, params: HopperParams | None = None,
             lyapunov: OrbitalLyapunov | None = None, propagator: StatePropagator | None = None,
             robot: Robot = PAPER, controls=None) -> SpaceInformation:
    """The space the configured planner searches for `robot` (default the paper's hopper): its box (unless the
    config sets one) and ground (its leg length), its orbital Lyapunov function (robot.lyapunov(), unless given),
    the policy as control sampler (or `controls`, a ControlSampler: e.g. LawControlSampler, which needs no
    policy), the propagator (default: the fast model of `params`, default the robot's, at the robot's step), and
    the margin its nodes keep in the robot's ellipse units (the clearance asked for, which spares the step into
    the goal region, else the planner's own)."""
    params = robot.params if params is None else params
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    box = PlanningBox.for_robot(robot) if config.box is None else config.box
    valid = StateValidity(box, params.l0 if config.min_height is None else config.min_height)
    si = SpaceInformation(lyapunov=lyapunov, validity=valid, node_validity=valid,
                          propagator=propagator or make_propagator("fast", params, dt=robot.dt),
                          controls=controls if controls is not None else PolicyControlSampler(policy),
                          max_step_v=config.max_step_v, funnels=config.funnels or AssumedFunnels(lyapunov.c),
                          to_paper=map_state((1.0, 1.0), robot, PAPER))
    if config.clearance is not None:
        return si.with_intermediate_margin(config.clearance)
    margin = PLANNERS[config.planner].margin(config.options)
    return si.with_margin(margin) if margin else si


def build_planner(policy, config: PlannerConfig | None = None, *, params: HopperParams | None = None,
                  lyapunov: OrbitalLyapunov | None = None, propagator: StatePropagator | None = None,
                  robot: Robot = PAPER, controls=None) -> Planner:
    """The configured planner over its space (space_of) for `robot` (default the paper's hopper)."""
    config = config or PlannerConfig()
    si = space_of(policy, config, params=params, lyapunov=lyapunov, propagator=propagator, robot=robot,
                  controls=controls)
    return PLANNERS[config.planner].make(si, config.goal_v, config.options)
