"""One apex-to-apex step behind one method, as OMPL's StatePropagator: the planner and the
execution plant never see the kernel's output array or a raw status code."""

from __future__ import annotations

import numpy as np

from workers.model import fast
from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.status import StepStatus

METHODS = ("fast", "reference")


class Propagator:
    """propagate(x, u) -> (next apex state, StepStatus); the next state is None unless the step is OK.

    method "fast" is the numba kernel (µs per step); "reference" the solve_ivp path (ms per step)."""

    def __init__(self, params: HopperParams = DEFAULT_PARAMS, method: str = "fast", dt: float = fast.DEFAULT_DT,
                 rtol: float | None = None):
        """rtol: the reference path's tolerance (default its own, 1e-12)."""
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.params = params
        self.method = method
        self.dt = float(dt)
        self.rtol = rtol
        self._p = params.as_tuple()
        self._out = np.empty(fast.N_OUT)
        self.last_mcot = float("nan")  # MCOT of the last successful step

    def propagate(self, x, u) -> tuple[tuple[float, float] | None, StepStatus]:
        if self.method == "fast":
            m, g, l0, k, eps, t_max = self._p
            code = fast.step_one(float(x[0]), float(x[1]), float(u[0]), float(u[1]), float(u[2]),
                                 m, g, l0, k, eps, t_max, self.dt, self._out)
            status = StepStatus(code)
            if status != StepStatus.OK:
                return None, status
            self.last_mcot = float(self._out[fast.OUT_MCOT])
            return (float(self._out[fast.OUT_NEXT_XDOT]), float(self._out[fast.OUT_NEXT_Y])), status
        from workers.model.reference import step_reference

        tol = {} if self.rtol is None else {"rtol": self.rtol, "atol": self.rtol}
        status, v = step_reference(float(x[0]), float(x[1]), float(u[0]), float(u[1]), float(u[2]), self.params, **tol)
        if status != StepStatus.OK:
            return None, status
        self.last_mcot = float(v["mcot"])
        return (float(v["next_xdot"]), float(v["next_y"])), status
