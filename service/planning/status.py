"""How a plan request ended: a status apart from the path, like OMPL's PlannerStatus."""

from __future__ import annotations

from enum import Enum

from service.planning.goal import GOAL_V


class PlanStatus(str, Enum):
    FOUND = "found"
    NO_PATH = "no_path"
    TIME_BUDGET_EXCEEDED = "time_budget_exceeded"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    PlanStatus.FOUND: f"a path reaches the goal region V(x; x_goal) <= {GOAL_V:g}",
    PlanStatus.NO_PATH: "no path within the node and iteration budget; the closest node is reported",
    PlanStatus.TIME_BUDGET_EXCEEDED: "the time budget ran out before a path was found; the closest node is reported",
    PlanStatus.INVALID_START: "the start lies outside the planning box or at an apex height <= l0",
    PlanStatus.INVALID_GOAL: "the goal lies outside the planning box or at an apex height <= l0",
}
