"""Controllers of an execution: what the robot does at each apex, given the plan's step.

A Controller is handed the measured apex state and the step's target (the fixed point the plan
steers towards and the control it planned) and answers with a control; the executor runs any
controller the same way. `revise` lets a controller change the remaining plan before a step
(the replanning one does). A new controller is a class beside these, registered in CONTROLLERS.

- FeedbackController: the policy at the measured state, towards the step's fixed point (the paper);
- OpenLoopController: the planned controls, replayed;
- ReplanController: feedback, and when the measured state has left the funnel the plan composed
  (V > c times the planner's funnel scale), a new plan from there to the goal, within a time budget;
- OnlineController: Eqs. 5-7 solved at the measured state (workers/online.py), warm-started
  from the policy's control there; OnlineReplanController: that, and replanning as ReplanController.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from service.planning.goal import GOAL_V
from service.planning.planners import PlannerConfig, build_planner
from service.planning.sampling import PolicyControlSampler
from service.planning.termination import Termination
from workers.model import OrbitalLyapunov

#: Replans a trial may make, and each one's time budget.
MAX_REPLANS = 10
REPLAN_BUDGET_MS = 200.0
#: A plan's states lie on its funnels' level exactly: the plant's 1e-8 from the planner's model must
#: not count as having left one.
REPLAN_SLACK = 1e-6
#: online-adaptive hedges its control over the plant's models whose posterior weight is at least this.
HEDGE_WEIGHT = 0.01


@dataclass(frozen=True)
class StepTarget:
    """One step of the plan as the controller sees it: the limit cycle to steer towards and the
    planned control (while holding the goal: the goal cycle's passive control)."""

    fixed_point: tuple[float, float]
    control: tuple[float, float, float]


class Controller(ABC):
    """control(state, target) -> control, per step; what it records per trial in record()."""

    name: ClassVar[str]

    @classmethod
    def for_plan(cls, policy, goal, *, planner_config: PlannerConfig | None = None,
                 lyapunov: OrbitalLyapunov = OrbitalLyapunov()) -> "Controller":
        """The controller for executions of a plan to `goal` made with `policy` and `planner_config`."""
        return cls()

    def start_trial(self, rng: np.random.Generator) -> None:
        """A new trial begins; rng is the trial's own stream (the pushes draw from it too)."""

    def revise(self, x, k: int, targets: list[StepTarget]) -> list[StepTarget]:
        """The plan's targets from step k on, as the controller will follow them from state x;
        a list ending before k means nothing is left to do."""
        return targets

    @abstractmethod
    def control(self, x, target: StepTarget) -> tuple[float, float, float]:
        ...

    def record(self) -> dict:
        """What the controller did in the trial, beside its steps (the Trial's fields)."""
        return {}

    def step_record(self) -> dict:
        """What the controller did in the step it just controlled, beside the step (ExecutedStep's fields)."""
        return {}


class FeedbackController(Controller):
    name = "feedback"

    def __init__(self, policy):
        self.controls = PolicyControlSampler(policy)

    @classmethod
    def for_plan(cls, policy, goal, **_):
        return cls(policy)

    def control(self, x, target):
        return self.controls.select(target.fixed_point, x)


class OpenLoopController(Controller):
    name = "open-loop"

    def control(self, x, target):
        return tuple(target.control)


class ReplanController(FeedbackController):
    name = "replan"

    def __init__(self, policy, goal, *, planner_config: PlannerConfig | None = None,
                 lyapunov: OrbitalLyapunov = OrbitalLyapunov(), budget_ms: float = REPLAN_BUDGET_MS):
        super().__init__(policy)
        self.goal = (float(goal[0]), float(goal[1]))
        self.lyapunov = lyapunov
        self.budget_ms = budget_ms
        self.planner = build_planner(policy, planner_config, lyapunov=lyapunov)  # replans made the way the plan was
        # the plan's funnels: V <= funnel_scale x the level of the step's fixed point (c, or c* verified)
        self.replan_scale = self.planner.funnel_scale * (1 + REPLAN_SLACK)
        self.replans = 0
        self._rng: np.random.Generator | None = None

    @property
    def replan_v(self) -> float:
        """The V beyond which it replans, on the assumed funnels (c x replan_scale)."""
        return self.lyapunov.c * self.replan_scale

    @classmethod
    def for_plan(cls, policy, goal, *, planner_config=None, lyapunov=OrbitalLyapunov()):
        return cls(policy, goal, planner_config=planner_config, lyapunov=lyapunov)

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


class _Online:
    """The online solve in place of the policy's control (mixed into a policy controller)."""

    def _start_online(self, lyapunov: OrbitalLyapunov, goal=None) -> None:
        from workers.online import OnlineSolver

        self.solver = OnlineSolver(lyapunov, theta_hint=lambda fp: self.controls.select(fp, fp)[0])
        self.lyapunov = lyapunov
        self.goal = None if goal is None else (float(goal[0]), float(goal[1]))
        self._last = None

    def aim(self, x, target: StepTarget) -> tuple[float, float]:
        """The fixed point the solve steers to: the step's, except on the plan's last funnel (a fixed point inside
        the goal region) from a state inside the goal's own funnel, where the goal's cycle itself: the plan's
        fixed point there may be one moved against the policy's miss, and landing on it is not landing on the goal."""
        fp, L = target.fixed_point, self.lyapunov
        if self.goal is not None and L.at(fp, self.goal) <= GOAL_V and L.at(x, self.goal) <= L.c:
            return self.goal
        return fp

    def _solve(self, x, target: StepTarget, params=None):
        fp = self.aim(x, target)
        warm = self.controls.select(fp, x)  # the policy's control: the first start
        self._last = self.solver.solve(x, fp, warm=warm, params=params)
        return self._last.control

    def control(self, x, target):
        return self._solve(x, target)

    def step_record(self):
        return {} if self._last is None else {"fallback": self._last.fallback, "online_target": self._last.target}


class OnlineController(_Online, FeedbackController):
    name = "online"

    def __init__(self, policy, lyapunov: OrbitalLyapunov = OrbitalLyapunov(), goal=None):
        FeedbackController.__init__(self, policy)
        self._start_online(lyapunov, goal)

    @classmethod
    def for_plan(cls, policy, goal, *, lyapunov=OrbitalLyapunov(), **_):
        return cls(policy, lyapunov, goal)


class OnlineReplanController(_Online, ReplanController):
    name = "online-replan"

    def __init__(self, policy, goal, **kw):
        ReplanController.__init__(self, policy, goal, **kw)
        self._start_online(self.lyapunov, goal)


class AdaptiveOnlineController(OnlineController):
    """online, each solve on the plant's mass and leg stiffness as estimated from the trial's
    transitions so far (online.PlantEstimator), its control then hedged over the estimator's models: the one
    that minimises V_k+1 expected over their posterior (OnlineSolver.hedge); the estimates are recorded per step."""

    name = "online-adaptive"

    def __init__(self, policy, lyapunov: OrbitalLyapunov = OrbitalLyapunov(), goal=None):
        from workers.online import PlantEstimator

        super().__init__(policy, lyapunov, goal)
        self.estimator = PlantEstimator(lyapunov=lyapunov)
        self._pending = None

    def start_trial(self, rng):
        self.estimator.reset()
        self._pending = None

    def control(self, x, target):
        if self._pending is not None:  # the last step's outcome, as measured now
            self.estimator.observe(*self._pending, x)
        u = self._solve(x, target, params=self.estimator.params())
        models = [(w, self.estimator.params(f)) for w, f in self.estimator.posterior if w >= HEDGE_WEIGHT]
        if len(models) > 1:
            u = self.solver.hedge(x, self.aim(x, target), u, models)
        self._pending = (x, u)
        return u

    def step_record(self):
        return {**super().step_record(), "estimate": self.estimator.estimate()}

    def record(self):
        return {"estimate": self.estimator.estimate()}


CONTROLLERS: dict[str, type[Controller]] = {c.name: c for c in (FeedbackController, OpenLoopController,
                                                                 ReplanController, OnlineController,
                                                                 OnlineReplanController, AdaptiveOnlineController)}


def make_controller(name: str, policy, goal, *, planner_config: PlannerConfig | None = None,
                    lyapunov: OrbitalLyapunov = OrbitalLyapunov()) -> Controller:
    """The controller of that name, for executions of a plan made with planner_config."""
    if name not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {name!r}")
    return CONTROLLERS[name].for_plan(policy, goal, planner_config=planner_config, lyapunov=lyapunov)
