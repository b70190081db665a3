"""The planning space and its validity predicate (OMPL's StateValidityChecker): which apex
states a plan may visit."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

from workers.model import DEFAULT_PARAMS, OrbitalLyapunov, StatePropagator, StepOutcome


@dataclass(frozen=True)
class PlanningBox:
    """The box RANDOM_STATE samples from; every node of a plan lies in it."""

    xdot: tuple[float, float] = (0.0, 7.0)  # m/s
    y: tuple[float, float] = (1.0, 2.0)  # m

    def contains(self, x) -> bool:
        return self.xdot[0] <= x[0] <= self.xdot[1] and self.y[0] <= x[1] <= self.y[1]

    @classmethod
    def for_robot(cls, robot) -> "PlanningBox":
        return cls(tuple(robot.xdot_range), tuple(robot.y_range))

    def shrunk(self, dx: float, dy: float) -> "PlanningBox":
        """The box with dx, dy taken off each side."""
        return PlanningBox((self.xdot[0] + dx, self.xdot[1] - dx), (self.y[0] + dy, self.y[1] - dy))


@dataclass(frozen=True)
class StateValidity:
    """A valid state is finite, inside the box, and above the apex height limit (default l0:
    below it the leg cannot touch down at any angle)."""

    box: PlanningBox = PlanningBox()
    min_height: float = DEFAULT_PARAMS.l0

    @classmethod
    def for_robot(cls, robot) -> "StateValidity":
        """The robot's box, above its leg length."""
        return cls(PlanningBox.for_robot(robot), robot.params.l0)

    def __call__(self, x) -> bool:
        return math.isfinite(x[0]) and math.isfinite(x[1]) and self.box.contains(x) and x[1] > self.min_height

    def explain(self, x) -> str:
        """Why x is not valid (for messages), or "" when it is."""
        if not (math.isfinite(x[0]) and math.isfinite(x[1])):
            return f"({x[0]}, {x[1]}) is not finite"
        if not self.box.contains(x):
            # the box's floor is open where it is the ground limit (y must lie above l0): said as "(" (issue 31's trial)
            opening = "(" if self.min_height >= self.box.y[0] else "["
            return (f"({x[0]:g}, {x[1]:g}) lies outside the planning box xdot in [{self.box.xdot[0]:g}, "
                    f"{self.box.xdot[1]:g}], y in {opening}{self.box.y[0]:g}, {self.box.y[1]:g}]")
        if not x[1] > self.min_height:
            return f"apex height {x[1]:g} m is not above the limit {self.min_height:g} m (the leg length l0)"
        return ""


DEFAULT_BOX = PlanningBox()


@dataclass(frozen=True)
class AssumedFunnels:
    """The paper's funnels: every fixed point's region of attraction is V <= c (assumed, not verified)."""

    c: float = 1.0
    name: str = "assumed"

    def level(self, x_fixed) -> float:
        return self.c


@dataclass(frozen=True)
class VerifiedFunnels:
    """Funnels of the levels c* verified for the policy in use (workers/funnels.py) at the fixed points of
    its table. A fixed point placed between them gets the smallest c* of the table's points within
    `radius` ellipse units of it (the policy is verified only there: between them it generalises, and the
    smallest neighbour is the cautious guess), and 0 (no funnel: nothing may be placed) when none is that close."""

    points: tuple[tuple[float, float], ...]
    levels: tuple[float, ...]
    lyapunov: OrbitalLyapunov = OrbitalLyapunov()
    radius: float = 1.0
    name: str = "verified"

    def __post_init__(self) -> None:
        if len(self.points) != len(self.levels) or not self.points:
            raise ValueError("verified funnels need one level per fixed point, and at least one")

    def level(self, x_fixed) -> float:
        L, r2 = self.lyapunov, self.radius * self.radius
        best = math.inf
        for (a, b), c_star in zip(self.points, self.levels):
            d = ((x_fixed[0] - a) / L.s1) ** 2 + ((x_fixed[1] - b) / L.s2) ** 2
            if d <= r2 and c_star < best:
                best = c_star
        return 0.0 if best == math.inf else best


@dataclass(frozen=True)
class TrainingHull:
    """The convex hull of the fixed points a policy was trained on: inside it the policy interpolates its
    table, outside it extrapolates (its steps land off the fixed point they aim at)."""

    points: tuple[tuple[float, float], ...]

    @classmethod
    def of(cls, policy) -> "TrainingHull | None":
        """From the policy's checkpoint (None for one that does not say where it was trained)."""
        meta = getattr(policy, "meta", None) or {}
        points = (meta.get("trained_on") or {}).get("fixed_points")
        return cls(tuple((float(a), float(b)) for a, b in points)) if points else None

    def contains(self, x, tol: float = 1e-9) -> bool:
        import numpy as np
        from scipy.spatial import QhullError

        x = np.asarray(x, float)
        try:
            return bool(_delaunay(self.points).find_simplex(x, tol=tol) >= 0)
        except QhullError:  # fewer than 3 points, or all on a line: their bounding box stands for the hull
            pts = np.asarray(self.points, float)
            return bool(np.all(pts.min(0) - tol <= x) and np.all(x <= pts.max(0) + tol))


@lru_cache(maxsize=8)
def _delaunay(points: tuple[tuple[float, float], ...]):
    from scipy.spatial import Delaunay

    return Delaunay(points)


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
    funnels: AssumedFunnels | VerifiedFunnels = AssumedFunnels()  # each fixed point's region's level
    # the margin binds the plan's intermediate states only: a step that lands in the goal region needs only `validity`
    margin_spares_goal: bool = False
    # (speed, length) factors mapping the robot's apex states onto the paper's hopper (robot.map_state): the paper's
    # rules that measure (xdot, y) in plain units (NEAREST_NEIGHBOR, NEW_FIXED_POINT's direction) measure a
    # robot's mapped, so a dynamically similar robot grows the same tree. (1.0, 1.0) for the paper.
    to_paper: tuple[float, float] = (1.0, 1.0)

    @property
    def box(self) -> PlanningBox:
        return self.validity.box

    def with_margin(self, margin: float) -> "SpaceInformation":
        """The same space whose nodes keep `margin` ellipse units inside the box and above the ground (measured
        from the fixed points' own validity: a second call replaces the first margin)."""
        if margin <= 0:
            return replace(self, node_validity=self.validity)
        return self._shrunk(margin)

    def with_intermediate_margin(self, margin: float) -> "SpaceInformation":
        """with_margin for the plan's intermediate states: the step that reaches the goal region is spared."""
        return replace(self.with_margin(margin), margin_spares_goal=True)

    def _shrunk(self, margin: float) -> "SpaceInformation":
        L = self.lyapunov
        inner = StateValidity(self.validity.box.shrunk(margin * L.s1, margin * L.s2),
                              self.validity.min_height + margin * L.s2)
        return replace(self, node_validity=inner)

    def step(self, x, u, in_goal=None) -> StepOutcome | None:
        """SIMULATION: the step (its next apex state, MCOT, distance, energy), or None when it fails or lands on
        an invalid state. in_goal(x): whether x is in the goal region (where margin_spares_goal lets it sit inside
        the margin)."""
        step = self.propagator.propagate(x, u)
        if not step.ok:
            return None
        nxt = step.next_state
        if not self.node_validity(nxt):
            spared = self.margin_spares_goal and in_goal is not None and self.validity(nxt) and in_goal(nxt)
            return step if spared else None
        return step

    def edge_valid(self, x_new, x_fixed) -> bool:
        """The step stays inside its own funnel bound (max_step_v), when one is set."""
        return self.max_step_v is None or self.lyapunov.at(x_new, x_fixed) <= self.max_step_v
