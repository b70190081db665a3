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
