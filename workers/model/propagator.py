"""One apex-to-apex step behind one method, as OMPL's StatePropagator: the planner, the verifier,
the execution plant and the figures take a StatePropagator and never see the kernel's output
array, a raw status code or the name of a method.

    FastPropagator       the numba RK4 kernel (µs per step): what plans are made with
    ReferencePropagator  solve_ivp with events (ms per step): the truth that checks them

`make_propagator(method, params)` is the one place a method's name is turned into one.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from functools import lru_cache
from typing import ClassVar

import numpy as np

from workers.model import fast
from workers.model.outcomes import StepBatch, StepOutcome
from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.robot import robot_dt
from workers.model.status import StepStatus

#: Batches at least this large use the multi-threaded kernel (when allowed).
PARALLEL_THRESHOLD = 512


@lru_cache(maxsize=64)
def params_array(params: HopperParams) -> np.ndarray:
    """The parameters as the kernels take them (cached: read-only, one per parameter set)."""
    a = np.array(params.as_tuple())
    a.setflags(write=False)
    return a


class StatePropagator(ABC):
    """propagate(x, u) -> StepOutcome (the next apex state, None unless the step is OK, its status, MCOT,
    distance and energy); batch(states, controls) -> StepBatch for N validated rows at once."""

    method: ClassVar[str]

    def __init__(self, params: HopperParams = DEFAULT_PARAMS):
        self.params = params

    @abstractmethod
    def propagate(self, x, u) -> StepOutcome:
        ...

    @abstractmethod
    def batch(self, states: np.ndarray, controls: np.ndarray, *, parallel: bool | None = None) -> StepBatch:
        ...


def _batch_of(out: np.ndarray, status: np.ndarray) -> StepBatch:
    # Views into one buffer: no copies on the hot path.
    return StepBatch(next_states=out[:, :2], mcot=out[:, fast.OUT_MCOT], e_spring=out[:, fast.OUT_E_SPRING],
                     e_pc=out[:, fast.OUT_E_PC], e_pr=out[:, fast.OUT_E_PR], distance=out[:, fast.OUT_DISTANCE],
                     t_stance=out[:, fast.OUT_T_STANCE], status=status)


class FastPropagator(StatePropagator):
    method = "fast"

    def __init__(self, params: HopperParams = DEFAULT_PARAMS, *, dt: float | None = None):
        """dt: the RK4 step (default the paper's DEFAULT_DT in the time unit of `params`: robot_dt)."""
        super().__init__(params)
        self.dt = float(robot_dt(params, fast.DEFAULT_DT) if dt is None else dt)
        self._p = params.as_tuple()
        self._out = np.empty(fast.N_OUT)

    def propagate(self, x, u):
        m, g, l0, k, eps, t_max = self._p
        status = StepStatus(fast.step_one(float(x[0]), float(x[1]), float(u[0]), float(u[1]), float(u[2]),
                                          m, g, l0, k, eps, t_max, self.dt, self._out))
        if status != StepStatus.OK:
            return StepOutcome(None, status)
        out = self._out
        return StepOutcome.done((float(out[fast.OUT_NEXT_XDOT]), float(out[fast.OUT_NEXT_Y])), float(out[fast.OUT_MCOT]),
                                float(out[fast.OUT_DISTANCE]), self.params)

    def batch(self, states, controls, *, parallel=None):
        n = states.shape[0]
        out = np.empty((n, fast.N_OUT))
        status = np.empty(n, dtype=np.int8)
        use_threads = (n >= PARALLEL_THRESHOLD) if parallel is None else parallel
        kernel = fast.step_batch_parallel if use_threads else fast.step_batch
        kernel(states, controls, params_array(self.params), self.dt, out, status)
        return _batch_of(out, status)


class ReferencePropagator(StatePropagator):
    method = "reference"

    def __init__(self, params: HopperParams = DEFAULT_PARAMS, *, rtol: float | None = None,
                 units: HopperParams | None = None):
        """rtol: the tolerance of solve_ivp (rtol, and atol = rtol in the paper's units, applied in the units of
        `units`, default `params`: reference.state_atol; default the reference path's own, 1e-12). units: the
        nominal robot's params for a plant with model error, so its tolerances stay the robot's."""
        super().__init__(params)
        self.rtol = rtol
        self._tol = {} if rtol is None else {"rtol": rtol, "atol": rtol}
        if units is not None:
            self._tol["units"] = units

    def _step(self, x, u):
        from workers.model.reference import step_reference

        return step_reference(float(x[0]), float(x[1]), float(u[0]), float(u[1]), float(u[2]), self.params,
                              **self._tol)

    def propagate(self, x, u):
        status, v = self._step(x, u)
        if status != StepStatus.OK:
            return StepOutcome(None, status)
        return StepOutcome.done((float(v["next_xdot"]), float(v["next_y"])), float(v["mcot"]), float(v["distance"]),
                                self.params)

    def batch(self, states, controls, *, parallel=None):
        n = states.shape[0]
        out = np.full((n, fast.N_OUT), np.nan)
        status = np.empty(n, dtype=np.int8)
        for i in range(n):
            st, v = self._step(states[i], controls[i])
            status[i] = st
            out[i] = (v["next_xdot"], v["next_y"], v["e_spring"], v["e_pc"], v["e_pr"], v["distance"], v["mcot"],
                      v["t_stance"])
        return _batch_of(out, status)


PROPAGATORS: dict[str, type[StatePropagator]] = {p.method: p for p in (FastPropagator, ReferencePropagator)}
METHODS = tuple(PROPAGATORS)


def make_propagator(method: str = "fast", params: HopperParams = DEFAULT_PARAMS, **options) -> StatePropagator:
    """The propagator of a method by name (options: dt for fast, rtol for reference)."""
    try:
        cls = PROPAGATORS[method]
    except KeyError:
        raise ValueError(f"method must be one of {', '.join(repr(m) for m in METHODS)}, got {method!r}") from None
    return cls(params, **options)
