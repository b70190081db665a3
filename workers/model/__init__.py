"""The hopper model: plain numbers in and out; knows nothing of Ray or the database.

Its names load with the submodule that defines them, when first asked for (PEP 562): code that only describes
a robot or a job (workers.model.robot, params, lyapunov: `hopper optimise` handing its job to a runner) does
not load numba and the compiled kernels (0.5-0.9 s of a command's start).
"""

from importlib import import_module

#: name -> the submodule that defines it
_SOURCES = {
    "LIMIT_CYCLE_VERSION": "cycle_version", "LimitCycle": "limit_cycle", "NoLimitCycleError": "limit_cycle",
    "bracket_limit_cycles": "limit_cycle", "find_limit_cycle": "limit_cycle",
    "OrbitalLyapunov": "lyapunov", "grid_initial_conditions": "lyapunov", "orbital_lyapunov": "lyapunov",
    "random_initial_conditions": "lyapunov",
    "StepBatch": "outcomes", "StepOutcome": "outcomes",
    "DEFAULT_PARAMS": "params", "HopperParams": "params",
    "PROPAGATORS": "propagator", "FastPropagator": "propagator", "ReferencePropagator": "propagator",
    "StatePropagator": "propagator", "make_propagator": "propagator",
    "StepStatus": "status",
    "apex_map": "step",
}

__all__ = [
    "DEFAULT_PARAMS", "HopperParams", "LIMIT_CYCLE_VERSION", "LimitCycle", "NoLimitCycleError", "OrbitalLyapunov", "PROPAGATORS", "FastPropagator",
    "ReferencePropagator", "StatePropagator", "StepBatch", "StepOutcome",
    "StepStatus", "apex_map", "bracket_limit_cycles", "find_limit_cycle", "grid_initial_conditions", "orbital_lyapunov",
    "random_initial_conditions", "make_propagator",
]
assert set(__all__) == set(_SOURCES)


def __getattr__(name: str):
    source = _SOURCES.get(name)
    if source is None:
        raise AttributeError(f"module 'workers.model' has no attribute {name!r}")
    value = getattr(import_module(f"workers.model.{source}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
