"""The outcome of one solve, reported like scipy.optimize.OptimizeResult: not converging is a result."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import Enum

from db.records import SolvedSample


class SolveStatus(str, Enum):
    SOLVED = "solved"
    FIXED_POINT = "fixed_point"
    INFEASIBLE = "infeasible"
    ITERATION_LIMIT = "iteration_limit"
    FAILED = "failed"

    @property
    def success(self) -> bool:
        return self in (SolveStatus.SOLVED, SolveStatus.FIXED_POINT)

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    SolveStatus.SOLVED: "optimum found; the decay condition holds",
    SolveStatus.FIXED_POINT: "x_k is the fixed point (V = 0): the limit cycle's control (theta*, 0, 0)",
    SolveStatus.INFEASIBLE: "no start found a control with V(x_k+1) <= (1 - alpha) V(x_k) within the bounds",
    SolveStatus.ITERATION_LIMIT: "iteration limit reached before a feasible optimum",
    SolveStatus.FAILED: "the solver stopped without a feasible point (line search or step failure)",
}


@dataclass(frozen=True)
class SolveResult(SolvedSample):
    """One row of the optimisation table, as a task returns it: the stored fields (db.records.SolvedSample)
    and how many starts the solver tried."""

    starts: int = 1

    def as_dict(self) -> dict:
        return asdict(self)
