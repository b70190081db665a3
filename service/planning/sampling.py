"""RANDOM_STATE and SELECT_INPUT: where the tree grows towards, and the control that grows it
(OMPL's StateSampler and DirectedControlSampler; the learned policy fills the latter)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.planning.space import PlanningBox, TrainingHull
from workers.control_laws import policy_control


@dataclass(frozen=True)
class UniformSampler:
    """Uniform in the planning box (the paper's RANDOM_STATE)."""

    box: PlanningBox

    def sample(self, rng: np.random.Generator) -> tuple[float, float]:
        return (float(rng.uniform(*self.box.xdot)), float(rng.uniform(*self.box.y)))


@dataclass(frozen=True)
class GoalBiasedSampler:
    """The goal itself with probability `bias`, else the inner sampler."""

    inner: UniformSampler
    goal: tuple[float, float]
    bias: float

    def sample(self, rng: np.random.Generator) -> tuple[float, float]:
        return self.goal if rng.uniform() < self.bias else self.inner.sample(rng)


class PolicyControlSampler:
    """SELECT_INPUT: the policy's control that drives x_near into x_fixed's region of attraction: the policy
    law's (workers/control_laws.py, which the controllers use too)."""

    def __init__(self, policy):
        self.policy = policy
        self.policy_id = getattr(policy, "policy_id", None)
        self.trained = TrainingHull.of(policy)  # where its table's fixed points lie (None: not known)

    def select(self, x_fixed, x_near) -> tuple[float, float, float]:
        return policy_control(self.policy, x_fixed, x_near)


class LawControlSampler:
    """SELECT_INPUT from a control law (workers/control_laws.py) instead of a policy: the online law solves
    Eqs. 5-7 at x_near towards x_fixed, so a robot with no trained policy yet can be planned for."""

    def __init__(self, law):
        self.law = law
        self.policy_id = None
        self.trained = None  # no table: nowhere the sampler extrapolates

    def select(self, x_fixed, x_near) -> tuple[float, float, float]:
        u = self.law.control(x_near, x_fixed)
        return (float(u[0]), float(u[1]), float(u[2]))


def online_control_sampler(robot=None) -> LawControlSampler:
    """The online law (no policy: its starts are the solver's own) on `robot` (default the paper's hopper)."""
    from workers.control_laws import make_law
    from workers.model.robot import PAPER

    return LawControlSampler(make_law("online", None, robot=PAPER if robot is None else robot))
