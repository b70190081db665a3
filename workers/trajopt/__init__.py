"""Eqs. 5-7 of the paper: the per-initial-condition trajectory optimisation."""

from workers.trajopt.problem import Bounds, DecayProblem, OptimiseSettings, decay_constraint, mcot_objective
from workers.trajopt.result import SolveResult, SolveStatus
from workers.trajopt.solver import solve_initial_condition, solve_initial_conditions

__all__ = ["Bounds", "DecayProblem", "OptimiseSettings", "SolveResult", "SolveStatus", "decay_constraint",
           "mcot_objective", "solve_initial_condition", "solve_initial_conditions"]
