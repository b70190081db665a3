"""Limit cycles: the foot angle theta* that maps an apex state onto itself with P_c = P_r = 0."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.reference import step_reference
from workers.model.status import StepStatus
from workers.model.step import apex_map


class NoLimitCycleError(ValueError):
    """No passive gait (P_c = P_r = 0) returns to this apex state."""


@dataclass(frozen=True)
class LimitCycle:
    xdot: float
    y: float
    theta: float  # theta*
    mcot: float  # MCOT of one step on the cycle
    error: float  # |x_{k+1} - x_k| with the reference path (one-step error)

    @property
    def fixed_point(self) -> tuple[float, float]:
        return (self.xdot, self.y)

    @property
    def control(self) -> tuple[float, float, float]:
        return (self.theta, 0.0, 0.0)


def _velocity_gain(theta: float, xdot: float, y: float, params: HopperParams) -> float:
    status, v = step_reference(xdot, y, theta, 0.0, 0.0, params)
    if status != StepStatus.OK:
        raise NoLimitCycleError(f"step failed at theta={theta}: {status.reason}")
    return v["next_xdot"] - xdot


def find_limit_cycle(xdot: float, y: float, params: HopperParams = DEFAULT_PARAMS,
                     theta_max: float = 1.2, n_scan: int = 241) -> LimitCycle:
    """theta* with P_c = P_r = 0 such that the apex (xdot, y) maps onto itself.

    With no actuation the step conserves energy, so x_{k+1} = x_k reduces to one equation,
    next_xdot(theta) = xdot. A fast-path scan over theta brackets the root where the gain
    changes from speeding up (foot behind) to braking (foot ahead); Brent's method on the
    reference path refines it to ~1e-14 rad."""
    if not (np.isfinite(xdot) and np.isfinite(y)):
        raise ValueError(f"fixed point must be finite, got ({xdot}, {y})")
    if xdot <= 0.0:
        raise NoLimitCycleError(f"no limit cycle at xdot={xdot}: a forward gait needs xdot > 0")
    if y <= params.l0 * np.cos(theta_max):
        raise NoLimitCycleError(f"no limit cycle at y={y}: the apex must lie above the touchdown height")
    thetas = np.linspace(0.0, theta_max, n_scan)
    batch = apex_map(np.tile([xdot, y], (n_scan, 1)), np.c_[thetas, np.zeros(n_scan), np.zeros(n_scan)], params)
    gain = batch.next_states[:, 0] - xdot
    ok = batch.ok
    for i in range(n_scan - 1):
        if ok[i] and ok[i + 1] and gain[i] > 0.0 >= gain[i + 1]:
            theta = brentq(_velocity_gain, thetas[i], thetas[i + 1], args=(xdot, y, params), xtol=1e-15, rtol=1e-15)
            status, v = step_reference(xdot, y, theta, 0.0, 0.0, params)
            error = float(np.hypot(v["next_xdot"] - xdot, v["next_y"] - y))
            return LimitCycle(float(xdot), float(y), float(theta), float(v["mcot"]), error)
    raise NoLimitCycleError(
        f"no limit cycle through apex ({xdot}, {y}): no foot angle in [0, {theta_max}] rad returns the apex velocity"
    )
