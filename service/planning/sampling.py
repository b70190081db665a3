"""RANDOM_STATE and SELECT_INPUT: where the tree grows towards, and the control that grows it
(OMPL's StateSampler and DirectedControlSampler; the learned policy fills the latter)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.planning.space import PlanningBox, TrainingHull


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
    """SELECT_INPUT: the policy's control that drives x_near into x_fixed's region of attraction.
    The one place the policy is called: the planners and the feedback controllers both use it."""

    def __init__(self, policy):
        self.policy = policy
        self.policy_id = getattr(policy, "policy_id", None)
        self.trained = TrainingHull.of(policy)  # where its table's fixed points lie (None: not known)

    def select(self, x_fixed, x_near) -> tuple[float, float, float]:
        u = self.policy(np.asarray(x_fixed, float), np.asarray(x_near, float))[0]
        return (float(u[0]), float(u[1]), float(u[2]))
