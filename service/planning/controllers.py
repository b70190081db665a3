"""Controllers of an execution: what the robot does at each apex, given the plan's step.

A Controller is a control law (workers/control_laws.py: policy, online, online-adaptive; none: the plan's
controls replayed) and how it follows the plan (Follow: as made; Replan: a new plan from where a push left the
plan's funnel). It is handed the measured apex state and the step's target (the fixed point the plan steers
towards and the control it planned) and answers with a control; the executor runs any controller the same
way. `revise` lets the following change the remaining plan before a step. CONTROLLERS names each composition:

- policy (the old name `feedback` still accepted): the policy at the measured state, towards the step's
  fixed point (the paper);
- open-loop: the planned controls, replayed;
- replan: the policy, and when the measured state has left the funnel the plan composed (V > c times the
  planner's funnel scale), a new plan from there to the goal, within a time budget;
- online: Eqs. 5-7 solved at the measured state (workers/online.py), warm-started from the policy's control
  there; online-replan: that, replanning as replan; online-adaptive: online on the plant's estimated m and k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.planning.goal import GOAL_V
from service.planning.planners import PlannerConfig, build_planner
from service.planning.termination import Termination
from service.planning.terrain_steering import control_over_foothold
from workers.control_laws import ControlLaw, make_law
from workers.model import OrbitalLyapunov
from workers.model.descent import descend
from workers.model.robot import PAPER, Robot
from workers.terrain_laws import TERRAIN_LAWS, make_terrain_law

#: Replans a trial may make, and each one's time budget.
MAX_REPLANS = 10
REPLAN_BUDGET_MS = 200.0
#: A plan's states lie on its funnels' level exactly: the plant's 1e-8 from the planner's model must
#: not count as having left one.
REPLAN_SLACK = 1e-6


@dataclass(frozen=True)
class StepTarget:
    """One step of the plan as the controller sees it: the limit cycle to steer towards and the
    planned control (while holding the goal: the goal cycle's passive control)."""

    fixed_point: tuple[float, float]
    control: tuple[float, float, float]


class Follow:
    """The plan followed as it was made."""

    def start_trial(self, rng: np.random.Generator) -> None:
        """A new trial begins; rng is the trial's own stream (the pushes draw from it too)."""

    def revise(self, x, k: int, targets: list[StepTarget]) -> list[StepTarget]:
        """The plan's targets from step k on, as the controller will follow them from state x;
        a list ending before k means nothing is left to do."""
        return targets

    def record(self) -> dict:
        return {}


class Replan(Follow):
    """A new plan from the measured state to the goal when it has left the step's funnel (at most MAX_REPLANS
    a trial), made the way the plan was."""

    def __init__(self, policy, goal, *, planner_config: PlannerConfig | None = None,
                 lyapunov: OrbitalLyapunov | None = None, budget_ms: float = REPLAN_BUDGET_MS, robot: Robot = PAPER,
                 controls=None):
        self.goal = (float(goal[0]), float(goal[1]))
        self.lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
        self.budget_ms = budget_ms
        # replans made the way the plan was, for the same robot (controls: the plan's sampler, when not a policy)
        self.planner = build_planner(policy, planner_config, lyapunov=self.lyapunov, robot=robot, controls=controls)
        # the plan's funnels: V <= funnel_scale x the level of the step's fixed point (c, or c* verified)
        self.replan_scale = self.planner.funnel_scale * (1 + REPLAN_SLACK)
        self.replans = 0
        self._rng: np.random.Generator | None = None

    @property
    def replan_v(self) -> float:
        """The V beyond which it replans, on the assumed funnels (c x replan_scale)."""
        return self.lyapunov.c * self.replan_scale

    def start_trial(self, rng):
        self.replans, self._rng = 0, rng

    def revise(self, x, k, targets):
        L = self.lyapunov
        fp = targets[k].fixed_point
        if L.at(x, fp) <= self.replan_scale * self.planner.level(fp) or self.replans >= MAX_REPLANS:
            return targets
        if L.at(x, self.goal) <= GOAL_V:
            return targets[:k]  # pushed into the goal region: nothing left to do
        new = self.planner.plan(x, self.goal, seed=int(self._rng.integers(1 << 31)), include_tree=False,
                                termination=Termination(max_nodes=1000, time_budget_ms=self.budget_ms))
        self.replans += 1
        if new.found and new.steps:
            return targets[:k] + [StepTarget(tuple(s.fixed_point), tuple(s.control)) for s in new.steps]
        return targets

    def record(self):
        return {"replans": self.replans}


class Controller:
    """control(state, target) -> control, per step, from its law (none: the planned control, open loop);
    revise from how it follows the plan; what both record per step and per trial."""

    name = "open-loop"

    def __init__(self, law: ControlLaw | None = None, following: Follow | None = None, *, name: str | None = None,
                 goal=None, lyapunov: OrbitalLyapunov | None = None):
        """lyapunov: default the law's (its robot's), the paper's without a law."""
        self.law, self.following = law, following or Follow()
        self.name = name or (self.name if law is None else law.name)
        self.goal = None if goal is None else (float(goal[0]), float(goal[1]))
        if lyapunov is None:
            lyapunov = law.lyapunov if law is not None else PAPER.lyapunov()
        self.lyapunov = lyapunov
        self.ground = None  # (terrain, the model's params): a flat law that measures over its next foothold

    def prepare(self, fixed_points) -> None:
        """Before the trials: the law finds what it can of the fixed points they aim at (a plan's and the goal)."""
        if self.law is not None:
            self.law.prepare(fixed_points)
        if self.ground is not None:  # the descent's kernel loaded here, not in the first decision (0.3 s)
            descend(self.ground[0], (0.0, 1.0, 1.5), 0.2, self.ground[1])

    def start_trial(self, rng: np.random.Generator) -> None:
        """A new trial begins; rng is the trial's own stream (the pushes draw from it too)."""
        if self.law is not None:
            self.law.start_trial()
        self.following.start_trial(rng)

    def revise(self, x, k: int, targets: list[StepTarget]) -> list[StepTarget]:
        return self.following.revise(x, k, targets)

    def aim(self, x, target: StepTarget) -> tuple[float, float]:
        """The fixed point the law steers to: the step's, except for a law that solves on the model on the plan's
        last funnel (a fixed point inside the goal region) from a state inside the goal's own funnel, where the
        goal's cycle itself: the plan's fixed point there may be one moved against the policy's miss, and landing
        on it is not landing on the goal."""
        fp, L = target.fixed_point, self.lyapunov
        if self.law.solves and self.goal is not None and L.at(fp, self.goal) <= GOAL_V and L.at(x, self.goal) <= L.c:
            return self.goal
        return fp

    def control(self, x, target: StepTarget) -> tuple[float, float, float]:
        if self.law is None:
            return tuple(target.control)
        return self.law.control(x, self.aim(x, target))

    def control_on(self, apex, x, target: StepTarget, next_target: StepTarget | None = None) -> tuple:
        """On a terrain: a law that sees it (workers/terrain_control.py) gets the apex (X, xdot, Y), and the fixed
        point the step after this one aims at (next_target's, aimed as this one's; None: this step's, as while
        holding the goal); any other the flat model's state x relative to the ground it last stood on
        (terrain-blind)."""
        if self.law is not None and getattr(self.law, "terrain_aware", False):
            nxt = None if next_target is None else self.aim(x, next_target)
            return self.law.control_at(apex, self.aim(x, target), next_fixed_point=nxt)
        if self.law is None or self.ground is None:
            return self.control(x, target)
        return self.control_over_foothold(apex, x, target)

    def control_over_foothold(self, apex, x, target: StepTarget) -> tuple[float, float, float]:
        """A flat law on a terrain it knows (self.ground: the terrain and the model's params): its control at the
        state the stance will see, (xdot, Y - h_next), h_next the foothold of that control's descent on the model,
        iterated as a terrain plan's SELECT_INPUT chose its controls (FOOTHOLD_TRIES; terrain_steering). Measured
        above the last foothold instead, the policy missed every plan whose ground changes height (a new user's
        trial: 0 % on stairs-up without pushes, where the plan's own controls replayed at 100 %)."""
        terrain, params = self.ground
        return control_over_foothold(lambda y: self.control((x[0], y), target), terrain, params, apex,
                                     apex[2] - x[1], x[1])

    def record(self) -> dict:
        """What the controller did in the trial, beside its steps (the Trial's fields)."""
        return {**self.following.record(), **({} if self.law is None else self.law.record())}

    def step_record(self) -> dict:
        """What the controller did in the step it just controlled, beside the step (ExecutedStep's fields)."""
        return {} if self.law is None else self.law.step_record()


#: Each controller: (its law, None for the planned controls; whether it replans).
CONTROLLERS: dict[str, tuple[str | None, bool]] = {
    "policy": ("policy", False), "open-loop": (None, False), "replan": ("policy", True),
    "online": ("online", False), "online-replan": ("online", True), "online-adaptive": ("online-adaptive", False)}
#: Names published before the one vocabulary, still accepted.
CONTROLLER_ALIASES = {"feedback": "policy"}


def controller_name(name: str) -> str:
    """The controller's name in the one vocabulary (an old name's new one)."""
    name = CONTROLLER_ALIASES.get(name, name)
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    return name


def make_controller(name: str, policy, goal, *, planner_config: PlannerConfig | None = None,
                    lyapunov: OrbitalLyapunov | None = None, robot: Robot = PAPER) -> Controller:
    """The controller of that name, for executions of a plan to `goal` made with planner_config for `robot`
    (its lyapunov function unless given, its model and actuator limits, its planning box for replans). policy None
    (a robot with no policy yet): the online laws solve from their own starts, and replans choose each step's
    control with the online law."""
    from service.planning.sampling import online_control_sampler

    name = controller_name(name)
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    law_name, replans = CONTROLLERS[name]
    controls = online_control_sampler(robot) if policy is None and replans else None
    following = Replan(policy, goal, planner_config=planner_config, lyapunov=lyapunov, robot=robot,
                       controls=controls) if replans else Follow()
    law = None if law_name is None else make_law(law_name, policy, lyapunov, robot=robot)
    return Controller(law, following, name=name, goal=goal, lyapunov=lyapunov)


#: A terrain plan's policy measuring the apex over the last foothold only: the paper's method on a terrain, the
#: baseline a user compares with (every other flat law measures over its next foothold on a terrain plan).
POLICY_BLIND = "policy-blind"
#: The controllers for a plan made on a terrain only: those that see it (their laws:
#: workers/terrain_laws.TERRAIN_LAWS), and the blind policy.
TERRAIN_CONTROLLERS = (*TERRAIN_LAWS, POLICY_BLIND)


def make_terrain_controller(name: str, policy, goal, terrain, *, planner_config: PlannerConfig | None = None,
                            lyapunov: OrbitalLyapunov | None = None, robot: Robot = PAPER, blind: bool = False,
                            **law_options) -> Controller:
    """A controller for executions on `terrain`: one of TERRAIN_CONTROLLERS (the plan followed as made, its law
    built on the terrain with law_options: margin, budget_ms, ...), or any of CONTROLLERS, its flat law measuring
    the apex over the foothold its control lands on (Controller.control_over_foothold); blind: over the last
    foothold, terrain-blind (the paper's method on a terrain: bench.terrain's blind baseline)."""
    if name == POLICY_BLIND:
        name, blind = "policy", True
    if name not in TERRAIN_LAWS:
        c = make_controller(name, policy, goal, planner_config=planner_config, lyapunov=lyapunov, robot=robot)
        if not blind:
            c.ground = (terrain, robot.params)
        else:
            c.name = POLICY_BLIND if name == "policy" else c.name
        return c
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    law = make_terrain_law(name, terrain, policy, lyapunov, robot=robot, **law_options)
    return Controller(law, Follow(), name=name, goal=goal, lyapunov=lyapunov)
