"""What an optimising planner minimises (OMPL's OptimizationObjective): a step's cost and a lower bound
of the cost still to come from any node, for branch and bound. One class per objective, one registry."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, Literal

from workers.model import StepOutcome


class Objective(ABC):
    """name: as requests give it; min_level: the lowest funnel level SST places a step's node at for it."""

    name: ClassVar[str]
    min_level: ClassVar[float]

    @abstractmethod
    def step_cost(self, step: StepOutcome) -> float:
        ...

    @abstractmethod
    def lower_bound(self) -> float:
        """A cost no further plan from a node can come in under (0: none known)."""


class Energy(Objective):
    """A plan's mechanical energy: each step's MCOT x m g x distance (Eq. 8's numerator). Energy gains from
    short steps (min_level 0.25)."""

    name = "energy"
    min_level = 0.25

    def step_cost(self, step: StepOutcome) -> float:
        return step.energy

    def lower_bound(self) -> float:
        return 0.0


class Steps(Objective):
    """A plan's steps. The fewest come from the longest steps (min_level 0.9: medians 4, 4, 3, 4 on the paper's
    scenarios against 4, 4, 3, 5 at 0.25)."""

    name = "steps"
    min_level = 0.9

    def step_cost(self, step: StepOutcome) -> float:
        return 1.0

    def lower_bound(self) -> float:
        return 1.0  # one more step at least


OBJECTIVES: dict[str, Objective] = {o.name: o for o in (Energy(), Steps())}
ObjectiveName = Literal[tuple(OBJECTIVES)]  # type: ignore[valid-type]
DEFAULT_OBJECTIVE = "energy"
