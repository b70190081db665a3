"""Eqs. 5-7 of the paper: the per-initial-condition trajectory optimisation.

The settings load with the package (settings.py: plain numbers); the problem (numba's kernels) and the
solver (scipy's SLSQP) only when they are asked for, so that code which merely describes a job (the REST
service, `hopper optimise` handing its job to a runner) never loads them.
"""

from workers.trajopt.result import SolveResult, SolveStatus
from workers.trajopt.settings import Bounds, OptimiseSettings

__all__ = ["Bounds", "DecayProblem", "OptimiseSettings", "SolveResult", "SolveStatus", "decay_constraint",
           "mcot_objective", "solve_initial_condition", "solve_initial_conditions"]


def __getattr__(name):
    if name in ("solve_initial_condition", "solve_initial_conditions"):
        from workers.trajopt import solver

        return getattr(solver, name)
    if name in ("DecayProblem", "decay_constraint", "mcot_objective"):
        from workers.trajopt import problem

        return getattr(problem, name)
    raise AttributeError(f"module 'workers.trajopt' has no attribute {name!r}")
