"""The hopper model: plain numbers in and out; knows nothing of Ray or the database."""

from workers.model.limit_cycle import LIMIT_CYCLE_VERSION, LimitCycle, NoLimitCycleError, bracket_limit_cycles, find_limit_cycle
from workers.model.lyapunov import OrbitalLyapunov, grid_initial_conditions, orbital_lyapunov, random_initial_conditions
from workers.model.outcomes import StepBatch, StepOutcome
from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.propagator import (PROPAGATORS, FastPropagator, ReferencePropagator, StatePropagator,
                                      make_propagator)
from workers.model.status import StepStatus
from workers.model.step import apex_map

__all__ = [
    "DEFAULT_PARAMS", "HopperParams", "LIMIT_CYCLE_VERSION", "LimitCycle", "NoLimitCycleError", "OrbitalLyapunov", "PROPAGATORS", "FastPropagator",
    "ReferencePropagator", "StatePropagator", "StepBatch", "StepOutcome",
    "StepStatus", "apex_map", "bracket_limit_cycles", "find_limit_cycle", "grid_initial_conditions", "orbital_lyapunov",
    "random_initial_conditions", "make_propagator",
]
