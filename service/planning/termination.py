"""Termination conditions handed in by the caller (OMPL's PlannerTerminationCondition)."""

from __future__ import annotations

import time
from dataclasses import dataclass


@dataclass
class Termination:
    """Stop after max_nodes iterations of Algorithm 1's loop, or after time_budget_ms (None: no limit)."""

    max_nodes: int = 1000
    time_budget_ms: float | None = None

    def __post_init__(self) -> None:
        if self.max_nodes < 1:
            raise ValueError("max_nodes must be >= 1")
        self._deadline = None

    def start(self) -> None:
        self._deadline = None if self.time_budget_ms is None else time.perf_counter() + self.time_budget_ms / 1000.0

    def out_of_time(self) -> bool:
        return self._deadline is not None and time.perf_counter() > self._deadline
