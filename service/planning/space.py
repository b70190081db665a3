"""The planning space and its validity predicate (OMPL's StateValidityChecker): which apex
states a plan may visit."""

from __future__ import annotations

import math
from dataclasses import dataclass

from workers.model import DEFAULT_PARAMS


@dataclass(frozen=True)
class PlanningBox:
    """The box RANDOM_STATE samples from; every node of a plan lies in it."""

    xdot: tuple[float, float] = (0.0, 7.0)  # m/s
    y: tuple[float, float] = (1.0, 2.0)  # m

    def contains(self, x) -> bool:
        return self.xdot[0] <= x[0] <= self.xdot[1] and self.y[0] <= x[1] <= self.y[1]

    def shrunk(self, dx: float, dy: float) -> "PlanningBox":
        """The box with dx, dy taken off each side."""
        return PlanningBox((self.xdot[0] + dx, self.xdot[1] - dx), (self.y[0] + dy, self.y[1] - dy))


@dataclass(frozen=True)
class StateValidity:
    """A valid state is finite, inside the box, and above the apex height limit (default l0:
    below it the leg cannot touch down at any angle)."""

    box: PlanningBox = PlanningBox()
    min_height: float = DEFAULT_PARAMS.l0

    def __call__(self, x) -> bool:
        return math.isfinite(x[0]) and math.isfinite(x[1]) and self.box.contains(x) and x[1] > self.min_height

    def explain(self, x) -> str:
        """Why x is not valid (for messages), or "" when it is."""
        if not (math.isfinite(x[0]) and math.isfinite(x[1])):
            return f"({x[0]}, {x[1]}) is not finite"
        if not self.box.contains(x):
            return (f"({x[0]:g}, {x[1]:g}) lies outside the planning box xdot in [{self.box.xdot[0]:g}, "
                    f"{self.box.xdot[1]:g}], y in [{self.box.y[0]:g}, {self.box.y[1]:g}]")
        if not x[1] > self.min_height:
            return f"apex height {x[1]:g} m is not above the limit {self.min_height:g} m (the leg length l0)"
        return ""


DEFAULT_BOX = PlanningBox()
