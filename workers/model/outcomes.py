"""What a step returns, as Crocoddyl's data objects hold what a model computed: one step (StepOutcome,
from StatePropagator.propagate) or N at once (StepBatch, from StatePropagator.batch and apex_map)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workers.model.equations import step_energy
from workers.model.params import HopperParams
from workers.model.status import StepStatus


@dataclass(frozen=True, slots=True)
class StepOutcome:
    """One apex-to-apex step: the next apex state (None unless the step is OK), its status, its mechanical
    cost of transport (Eq. 8), the ground it covered (m) and its mechanical energy (J); NaN when it failed."""

    next_state: tuple[float, float] | None
    status: StepStatus
    mcot: float = math.nan
    distance: float = math.nan
    energy: float = math.nan

    @property
    def ok(self) -> bool:
        return self.status == StepStatus.OK

    @classmethod
    def done(cls, next_state: tuple[float, float], mcot: float, distance: float,
             params: HopperParams) -> "StepOutcome":
        """A step that happened; its energy from its MCOT and distance (the one place a step's energy is made)."""
        return cls(next_state, StepStatus.OK, mcot, distance, step_energy(mcot, params.m, params.g, distance))


@dataclass(frozen=True)
class StepBatch:
    """Result of N steps. Failed rows hold NaN in every numeric field and a non-zero status."""

    next_states: np.ndarray  # (N, 2): next apex (xdot, y)
    mcot: np.ndarray  # (N,)
    e_spring: np.ndarray
    e_pc: np.ndarray
    e_pr: np.ndarray
    distance: np.ndarray
    t_stance: np.ndarray
    status: np.ndarray  # (N,) int8 StepStatus codes

    @property
    def ok(self) -> np.ndarray:
        return self.status == StepStatus.OK

    def reasons(self) -> list[str]:
        return [StepStatus(int(s)).reason for s in self.status]

    def __len__(self) -> int:
        return len(self.status)
