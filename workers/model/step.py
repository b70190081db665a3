"""apex_map: the batched apex-to-apex Poincare map of the hopper, the one entry point.

``apex_map(states (N,2), controls (N,3))`` returns a StepBatch. A step that cannot happen
physically is a per-row status with a reason; malformed input raises ValueError naming
the row.
"""

from __future__ import annotations

import math

import numpy as np

from workers.model import fast
from workers.model.outcomes import StepBatch
from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.propagator import make_propagator
from workers.model.robot import robot_dt

__all__ = ["StepBatch", "apex_map", "validate_inputs"]

def _as_batch(name: str, a, width: int) -> np.ndarray:
    # Cheap checks first: this runs on every call, including the planner's single steps.
    arr = a if (type(a) is np.ndarray and a.dtype == np.float64) else np.asarray(a, dtype=np.float64)
    if arr.ndim == 1 and arr.shape[0] == width:
        arr = arr.reshape(1, width)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(f"{name} must have shape (N, {width}), got {np.shape(a)}")
    # Neither check can overflow (a sum could, warning on huge finite numbers); a planner's single
    # step is checked in Python floats, 3x faster than a numpy reduction on two numbers.
    finite = all(map(math.isfinite, arr.ravel().tolist())) if arr.size <= 16 else bool(np.isfinite(arr).all())
    if not finite:
        row, col = map(int, np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"{name} row {row} column {col} is not a finite number ({float(arr[row, col])})")
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


def validate_inputs(states, controls) -> tuple[np.ndarray, np.ndarray]:
    """Shapes (N,2) and (N,3), finite numbers; a 1-D state/control is taken as one row."""
    x = _as_batch("states", states, 2)
    u = _as_batch("controls", controls, 3)
    if x.shape[0] != u.shape[0]:
        raise ValueError(f"states has {x.shape[0]} rows but controls has {u.shape[0]}")
    return x, u


def apex_map(states, controls, params: HopperParams = DEFAULT_PARAMS, *, method: str = "fast",
             dt: float | None = None, parallel: bool | None = None) -> StepBatch:
    """Map N apex states x_k = (xdot, y) with controls u_k = (theta, P_c, P_r) to x_{k+1}.

    method "fast" (numba RK4, the default) or "reference" (solve_ivp, slow and accurate): the
    propagator of that name (workers.model.propagator) steps the batch. ``parallel`` None: threads
    for large batches; False inside worker processes that already use every core. dt: the fast path's RK4 step
    (default the paper's DEFAULT_DT in the time unit of `params`, workers.model.robot.robot_dt)."""
    x, u = validate_inputs(states, controls)
    options = {} if dt is None or dt == robot_dt(params, fast.DEFAULT_DT) else {"dt": dt}  # only fast has a step
    return make_propagator(method, params, **options).batch(x, u, parallel=parallel)
