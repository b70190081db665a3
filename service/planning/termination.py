"""Termination conditions handed in by the caller (OMPL's PlannerTerminationCondition): the
planner stops at whichever comes first, and says which."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

#: Iterations allowed per node of the budget when the caller names none: an iteration whose
#: step is rejected adds no node, and this keeps a run of rejections finite.
ITERATIONS_PER_NODE = 10


@dataclass
class Termination:
    """Stop when the tree holds max_nodes nodes besides the start, after max_iterations
    iterations of Algorithm 1's loop (default ITERATIONS_PER_NODE x max_nodes), or after
    time_budget_ms of wall time (None: no limit)."""

    max_nodes: int = 1000
    max_iterations: int | None = None
    time_budget_ms: float | None = None
    #: set by the caller to end the run now (the REST API: the client disconnected)
    stop: threading.Event | None = None
    _deadline: float | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.max_nodes < 1:
            raise ValueError("max_nodes must be >= 1")
        if self.max_iterations is None:
            self.max_iterations = ITERATIONS_PER_NODE * self.max_nodes
        if self.max_iterations < 1:
            raise ValueError("max_iterations must be >= 1")
        if self.time_budget_ms is not None and not self.time_budget_ms >= 0:
            raise ValueError("time_budget_ms must be >= 0")

    def start(self) -> None:
        self._deadline = None if self.time_budget_ms is None else time.perf_counter() + self.time_budget_ms / 1000.0

    def out_of_time(self) -> bool:
        """The budget is spent, or the caller ended it (stop)."""
        if self.stop is not None and self.stop.is_set():
            return True
        return self._deadline is not None and time.perf_counter() > self._deadline

    def tree_full(self, tree_size: int) -> bool:
        return tree_size - 1 >= self.max_nodes  # the start is not counted
