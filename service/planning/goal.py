"""The goal: the region a plan must reach, and the goal-directed parts of the planners."""

from __future__ import annotations

import math
from dataclasses import dataclass

from workers.model import OrbitalLyapunov

#: A plan has reached its goal when V(x; x_goal) <= GOAL_V (the paper: "until V < 0.1").
GOAL_V = 0.1
#: The finishing step's tries: onto the goal's cycle, then onto fixed points inside the goal region moved
#: against the policy's miss (where it extrapolates, outside its table, it lands off the fixed point it aims at).
FINISH_TRIES = 4
#: ... those fixed points stay within this V of the goal: a controller that lands on the fixed point itself
#: (online) then ends well inside the goal region.
FINISH_V = 0.5 * GOAL_V


@dataclass(frozen=True)
class GoalRegion:
    """{x : V(x; goal) <= threshold}, in the Lyapunov metric of the goal's limit cycle."""

    goal: tuple[float, float]
    lyapunov: OrbitalLyapunov = OrbitalLyapunov()
    threshold: float = GOAL_V

    def v(self, x) -> float:
        return self.lyapunov.at(x, self.goal)

    def reached(self, x) -> bool:
        return self.v(x) <= self.threshold


@dataclass(frozen=True)
class StepOntoGoal:
    """A goal connection: from a node inside the goal's funnel (V(x; goal) <= roa_scale c), try
    the policy's step onto the goal's own limit cycle. finish: a plan meant for execution ends on
    the goal's own cycle even where a step whose fixed point lies in the goal region reached it."""

    roa_scale: float = 1.0
    finish: bool = False

    def applies(self, v_goal: float, level: float) -> bool:
        """level: the goal's funnel (c assumed, or c* verified)."""
        return v_goal <= self.roa_scale * level


def within_goal(region: GoalRegion, x) -> tuple[float, float]:
    """x moved towards the goal along the line between them until V(x; goal) <= FINISH_V."""
    v = region.v(x)
    if v <= FINISH_V:
        return (float(x[0]), float(x[1]))
    r = math.sqrt(FINISH_V / v)
    g = region.goal
    return (g[0] + r * (x[0] - g[0]), g[1] + r * (x[1] - g[1]))
