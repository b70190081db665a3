"""Per-row outcomes of one apex-to-apex step: a failed step is a status, never an exception."""

from __future__ import annotations

from enum import IntEnum


class StepStatus(IntEnum):
    OK = 0
    APEX_BELOW_TOUCHDOWN = 1
    HIT_GROUND = 2
    NO_MIDSTANCE = 3
    NO_TAKEOFF = 4
    NO_UPWARD_VELOCITY = 5

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    StepStatus.OK: "ok",
    StepStatus.APEX_BELOW_TOUCHDOWN: "apex at or below the touchdown height l0*cos(theta)",
    StepStatus.HIT_GROUND: "the body reached the ground (y <= 0) during stance",
    StepStatus.NO_MIDSTANCE: "no mid-stance (vertical velocity never reached 0) within t_max of touchdown",
    StepStatus.NO_TAKEOFF: "no take-off (leg never returned to l0) within t_max of touchdown",
    StepStatus.NO_UPWARD_VELOCITY: "take-off without upward velocity: no apex follows",
}
