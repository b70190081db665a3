"""The goal: the region a plan must reach, and the goal-directed parts of the planners."""

from __future__ import annotations

from dataclasses import dataclass

from workers.model import OrbitalLyapunov

#: A plan has reached its goal when V(x; x_goal) <= GOAL_V (the paper: "until V < 0.1").
GOAL_V = 0.1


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

    def in_basin(self, x) -> bool:
        """Inside the goal cycle's region of attraction (V <= c): its policy can take over."""
        return self.v(x) <= self.lyapunov.c
