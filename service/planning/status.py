"""How a plan request ended: a status apart from the path, like OMPL's PlannerStatus."""

from __future__ import annotations

from enum import Enum


class PlanStatus(str, Enum):
    FOUND = "found"
    NO_PATH = "no_path"
    TIMEOUT = "timeout"
    INVALID_START = "invalid_start"
    INVALID_GOAL = "invalid_goal"

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    PlanStatus.FOUND: "a path reaches V(x; x_goal) <= 0.1",
    PlanStatus.NO_PATH: "no path within the node budget N_p; the closest node is reported",
    PlanStatus.TIMEOUT: "the time budget ran out before a path was found; the closest node is reported",
    PlanStatus.INVALID_START: "the start lies outside the planning box or at an apex height <= l0",
    PlanStatus.INVALID_GOAL: "the goal lies outside the planning box or at an apex height <= l0",
}
