"""Eqs. 5-7 of the paper: the per-initial-condition trajectory optimisation.

The problem and its settings load with the package; the solver (scipy's SLSQP) only when it is
asked for, so that code which merely describes a job (the REST service) never loads it.
"""

from workers.trajopt.problem import Bounds, DecayProblem, OptimiseSettings, decay_constraint, mcot_objective
from workers.trajopt.result import SolveResult, SolveStatus

__all__ = ["Bounds", "DecayProblem", "OptimiseSettings", "SolveResult", "SolveStatus", "decay_constraint",
           "mcot_objective", "solve_initial_condition", "solve_initial_conditions"]


def __getattr__(name):
    if name in ("solve_initial_condition", "solve_initial_conditions"):
        from workers.trajopt import solver

        return getattr(solver, name)
    raise AttributeError(f"module 'workers.trajopt' has no attribute {name!r}")
