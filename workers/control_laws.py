"""Control laws: the control at a measured apex state that steers the hopper towards a fixed point.

A law knows the policy and the model, nothing of plans: an execution's controller (service/planning/
controllers.py) is a law and the way it follows the plan; the funnels job verifies a law's one-step funnels
(workers/funnels.py); POST /control answers a law's control. One name per law, in all three (LAWS):

- policy: the trained policy's control (the paper's method);
- online: Eqs. 5-7 solved at the state (workers/online.py), started from the policy's control there;
- online-adaptive: online, each solve on the plant's mass and leg stiffness as estimated from the trial's
  transitions so far (model.estimation.PlantEstimator); the estimates are recorded per step.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import lru_cache
from typing import ClassVar

import numpy as np

from workers.model import HopperParams, OrbitalLyapunov
from workers.model.robot import PAPER, Robot


def policy_control(policy, fixed_point, x) -> tuple[float, float, float]:
    """The policy's control at one state x towards fixed_point."""
    u = policy(np.asarray(fixed_point, float), np.asarray(x, float))[0]
    return (float(u[0]), float(u[1]), float(u[2]))


def online_solver(policy, lyapunov: OrbitalLyapunov | None = None, params: HopperParams | None = None, *,
                  robot: Robot = PAPER):
    """The online solver whose theta* hint is the policy's foot angle at the fixed point itself
    (OnlineSolver's docstring says why a hint); its solves keep the robot's actuator limits, and its lyapunov
    function and params default to the robot's. policy None: the hint is the middle of the fast path's bracket
    of theta* (limit_cycle.bracket_limit_cycles, a millisecond), not the exact root (50-100 ms)."""
    from workers.online import OnlineSolver

    hint = (lambda fp: policy_control(policy, fp, fp)[0]) if policy is not None else None
    solver = OnlineSolver(lyapunov, params, theta_hint=hint, robot=robot)
    if policy is None:
        solver.theta_hint = lambda fp: bracketed_theta(fp, solver.paper.params)
    return solver


def bracketed_theta(fixed_point, params: HopperParams) -> float:
    """The middle of the fast scan's bracket of theta* at fixed_point (a start for the solver: 0.2 without one).
    Kept per fixed point and params for the process: the scan (241 steps) cost more than a decision's solve."""
    return _bracket_middle(float(fixed_point[0]), float(fixed_point[1]), params)


@lru_cache(maxsize=4096)
def _bracket_middle(xdot: float, y: float, params: HopperParams) -> float:
    from workers.model.limit_cycle import bracket_limit_cycles

    b = bracket_limit_cycles([(xdot, y)], params)[0]
    return 0.2 if isinstance(b, str) else 0.5 * (b[0] + b[1])


class ControlLaw(ABC):
    """control(x, fixed_point) -> u for one state; batch(x_i, x_k) -> (N, 3) for many, one step each."""

    name: ClassVar[str]
    #: Whether the law solves on the model: steering to a fixed point moved against the policy's miss
    #: (a plan's last funnel) is then not steering to the goal (controllers.py, aim).
    solves: ClassVar[bool] = False
    #: Whether the law learns from a trial's steps (it then has no one-step funnel of its own).
    learns: ClassVar[bool] = False

    def __init__(self, policy, lyapunov: OrbitalLyapunov | None = None, params: HopperParams | None = None, *,
                 robot: Robot = PAPER):
        """lyapunov, params: default the robot's (the paper's: OrbitalLyapunov(), DEFAULT_PARAMS)."""
        self.robot = robot
        self.policy = policy
        self.lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
        self.params = robot.params if params is None else params

    def prepare(self, fixed_points) -> None:
        """Before the trials: what the law can find of the fixed points they will aim at (nothing by default)."""

    def start_trial(self) -> None:
        """A new trial begins."""

    @abstractmethod
    def control(self, x, fixed_point) -> tuple[float, float, float]:
        ...

    def batch(self, x_i: np.ndarray, x_k: np.ndarray) -> np.ndarray:
        return np.array([self.control(x_k[j], x_i[j]) for j in range(len(x_k))])

    def step_record(self) -> dict:
        """What the law did for the control it just answered (ExecutedStep's fields)."""
        return {}

    def record(self) -> dict:
        """What the law did in the trial (Trial's fields)."""
        return {}


class PolicyLaw(ControlLaw):
    name = "policy"

    def control(self, x, fixed_point):
        return policy_control(self.policy, fixed_point, x)

    def batch(self, x_i, x_k):
        return self.policy(x_i, x_k)


class OnlineLaw(ControlLaw):
    name = "online"
    solves = True

    def __init__(self, policy, lyapunov: OrbitalLyapunov | None = None, params: HopperParams | None = None, *,
                 robot: Robot = PAPER):
        super().__init__(policy, lyapunov, params, robot=robot)
        self.solver = online_solver(policy, self.lyapunov, self.params, robot=robot)
        self.last = None  # the last solve's OnlineControl

    def solve(self, x, fixed_point, warm=None, params: HopperParams | None = None):
        """The OnlineControl at x, started from `warm` (default: the policy's control there; none without a
        policy: the solver's own starts)."""
        if warm is None and self.policy is not None:
            warm = policy_control(self.policy, fixed_point, x)
        self.last = self.solver.solve(x, fixed_point, warm=warm, params=params)
        return self.last

    def control(self, x, fixed_point):
        return self.solve(x, fixed_point).control

    def batch(self, x_i, x_k):
        # the policy's controls as one batch, as its funnel samples them
        warm = self.policy(x_i, x_k) if self.policy is not None else [None] * len(x_k)
        return np.array([self.solve(x_k[j], x_i[j], warm=warm[j]).control for j in range(len(x_k))])

    def step_record(self):
        return {} if self.last is None else {"fallback": self.last.fallback, "online_target": self.last.target}


#: online-adaptive hedges its control over the plant's models whose posterior weight is at least this.
HEDGE_WEIGHT = 0.01


class AdaptiveOnlineLaw(OnlineLaw):
    """online, each solve on the plant's mass and leg stiffness as estimated from the trial's transitions so far
    (model.estimation.PlantEstimator), its control then hedged over the estimator's models: the one that minimises V_k+1
    expected over their posterior (OnlineSolver.hedge); the estimates are recorded per step."""

    name = "online-adaptive"
    learns = True

    def __init__(self, policy, lyapunov: OrbitalLyapunov | None = None, params: HopperParams | None = None, *,
                 robot: Robot = PAPER):
        from workers.model.estimation import PlantEstimator

        super().__init__(policy, lyapunov, params, robot=robot)
        self.estimator = PlantEstimator(self.params, lyapunov=self.lyapunov)
        self._pending = None

    def start_trial(self):
        self.estimator.reset()
        self._pending = None

    def control(self, x, fixed_point):
        if self._pending is not None:  # the last step's outcome, as measured now
            self.estimator.observe(*self._pending, x)
        u = self.solve(x, fixed_point, params=self.estimator.params()).control
        models = [(w, self.estimator.params(f)) for w, f in self.estimator.posterior if w >= HEDGE_WEIGHT]
        if len(models) > 1:  # two explanations of the steps so far: the control best for both, not for their average
            u = self.solver.hedge(x, fixed_point, u, models)
        self._pending = (x, u)
        return u

    def step_record(self):
        return {**super().step_record(), "estimate": self.estimator.estimate()}

    def record(self):
        return {"estimate": self.estimator.estimate()}


LAWS: dict[str, type[ControlLaw]] = {law.name: law for law in (PolicyLaw, OnlineLaw, AdaptiveOnlineLaw)}
#: The laws a one-step funnel verifies (the funnels job's `controller`).
FUNNEL_LAWS = tuple(name for name, law in LAWS.items() if not law.learns)


def make_law(name: str, policy, lyapunov: OrbitalLyapunov | None = None, params: HopperParams | None = None, *,
             robot: Robot = PAPER) -> ControlLaw:
    """The law of that name for `robot` (its lyapunov function, params and actuator limits unless given)."""
    if name not in LAWS:
        raise ValueError(f"control law must be one of {', '.join(LAWS)}, got {name!r}")
    return LAWS[name](policy, lyapunov, params, robot=robot)
