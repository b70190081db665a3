"""The planning space and its validity predicate (OMPL's StateValidityChecker): which apex
states a plan may visit."""

from __future__ import annotations

import math
from dataclasses import dataclass

from workers.model import DEFAULT_PARAMS, OrbitalLyapunov, StatePropagator, StepStatus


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


@dataclass(frozen=True)
class SpaceInformation:
    """What a planner needs to know of the problem's space, as OMPL's SpaceInformation bundles it:
    the metric (the orbital Lyapunov function), where fixed points may be placed (`validity`), where
    a step may land (`node_validity`, possibly with a margin), the propagator that simulates a step,
    and the control sampler that chooses its control (SELECT_INPUT: the policy). A planner is a class
    over this bundle; the same bundle serves every planner."""

    lyapunov: OrbitalLyapunov
    validity: StateValidity
    node_validity: StateValidity
    propagator: StatePropagator
    controls: object  # a ControlSampler: select(x_fixed, x) -> control
    max_step_v: float | None = None  # reject an edge whose x_new lands at V(x_new; x_fixed) above this

    @property
    def box(self) -> PlanningBox:
        return self.validity.box

    def with_margin(self, margin: float) -> "SpaceInformation":
        """The same space whose nodes keep `margin` ellipse units inside the box and above the ground."""
        if margin <= 0:
            return self
        L = self.lyapunov
        inner = StateValidity(self.validity.box.shrunk(margin * L.s1, margin * L.s2),
                              self.validity.min_height + margin * L.s2)
        return SpaceInformation(L, self.validity, inner, self.propagator, self.controls, self.max_step_v)

    def step(self, x, u) -> tuple[float, float] | None:
        """SIMULATION: the next apex state, or None when the step fails or lands on an invalid state."""
        nxt, status = self.propagator.propagate(x, u)
        if status != StepStatus.OK or not self.node_validity(nxt):
            return None
        return nxt

    def edge_valid(self, x_new, x_fixed) -> bool:
        """The step stays inside its own funnel bound (max_step_v), when one is set."""
        return self.max_step_v is None or self.lyapunov.at(x_new, x_fixed) <= self.max_step_v
