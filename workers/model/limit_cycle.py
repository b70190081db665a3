"""Limit cycles: the foot angle theta* that maps an apex state onto itself with P_c = P_r = 0."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from workers.model.cycle_version import LIMIT_CYCLE_VERSION  # noqa: F401 (the method's version: its own module)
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


def _check_apex(xdot: float, y: float, params: HopperParams, theta_max: float) -> None:
    if not (np.isfinite(xdot) and np.isfinite(y)):
        raise ValueError(f"fixed point must be finite, got ({xdot}, {y})")
    if xdot <= 0.0:
        raise NoLimitCycleError(f"no limit cycle at xdot={xdot:g}: a forward gait needs xdot > 0")
    if y <= params.l0 * np.cos(theta_max):
        raise NoLimitCycleError(f"no limit cycle at y={y:g}: the apex must lie above the touchdown height")


def bracket_limit_cycles(fixed_points, params: HopperParams = DEFAULT_PARAMS, theta_max: float = 1.2,
                         n_scan: int = 241) -> list[tuple[float, float] | str]:
    """For each apex state, the theta interval holding its limit cycle's theta*, or why there is none.

    One batched fast-path scan over theta for all of them: the gain next_xdot - xdot changes from
    speeding up (foot behind) to braking (foot ahead) across theta*. Cheap (~4 us per state and
    angle), so job requests are checked with it before anything is stored."""
    fixed_points = [(float(a), float(b)) for a, b in fixed_points]
    out: list[tuple[float, float] | str] = [""] * len(fixed_points)
    thetas = np.linspace(0.0, theta_max, n_scan)
    todo = []
    for j, (xdot, y) in enumerate(fixed_points):
        try:
            _check_apex(xdot, y, params, theta_max)
            todo.append(j)
        except (NoLimitCycleError, ValueError) as exc:
            out[j] = str(exc)
    if todo:
        states = np.repeat(np.array([fixed_points[j] for j in todo]), n_scan, axis=0)
        controls = np.c_[np.tile(thetas, len(todo)), np.zeros(len(states)), np.zeros(len(states))]
        batch = apex_map(states, controls, params)
        gain = (batch.next_states[:, 0] - states[:, 0]).reshape(len(todo), n_scan)
        ok = batch.ok.reshape(len(todo), n_scan)
        for row, j in enumerate(todo):
            g, o = gain[row], ok[row]
            hit = np.where(o[:-1] & o[1:] & (g[:-1] > 0.0) & (g[1:] <= 0.0))[0]
            xdot, y = fixed_points[j]
            out[j] = (float(thetas[hit[0]]), float(thetas[hit[0] + 1])) if len(hit) else (
                f"no limit cycle through apex ({xdot:g}, {y:g}): no foot angle in [0, {theta_max}] rad "
                "returns the apex velocity")
    return out


def find_limit_cycle(xdot: float, y: float, params: HopperParams = DEFAULT_PARAMS,
                     theta_max: float = 1.2, n_scan: int = 241) -> LimitCycle:
    """theta* with P_c = P_r = 0 such that the apex (xdot, y) maps onto itself.

    With no actuation the step conserves energy, so x_{k+1} = x_k reduces to one equation,
    next_xdot(theta) = xdot. A fast-path scan brackets the root (bracket_limit_cycles); Brent's
    method on the reference path refines it to ~1e-14 rad."""
    from scipy.optimize import brentq  # here, as in reference.py: importing the model skips scipy

    _check_apex(xdot, y, params, theta_max)
    bracket = bracket_limit_cycles([(xdot, y)], params, theta_max, n_scan)[0]
    if isinstance(bracket, str):
        raise NoLimitCycleError(bracket)
    theta = brentq(_velocity_gain, bracket[0], bracket[1], args=(xdot, y, params), xtol=1e-15, rtol=1e-15)
    status, v = step_reference(xdot, y, theta, 0.0, 0.0, params)
    error = float(np.hypot(v["next_xdot"] - xdot, v["next_y"] - y))
    return LimitCycle(float(xdot), float(y), float(theta), float(v["mcot"]), error)


@lru_cache(maxsize=4096)
def fast_cycle_theta(xdot: float, y: float, params: HopperParams = DEFAULT_PARAMS) -> float:
    """theta* of the cycle through (xdot, y) on the fast path (a law predicting with it holds its own model's
    cycle): Brent's method on the fast step's velocity gain inside the scan's bracket, to 1e-12 rad; a few
    milliseconds, once per fixed point and params in a process (find_limit_cycle's reference root: 50-100 ms)."""
    from scipy.optimize import brentq  # here, as in find_limit_cycle: importing the model skips scipy

    _check_apex(xdot, y, params, 1.2)
    bracket = bracket_limit_cycles([(xdot, y)], params)[0]
    if isinstance(bracket, str):
        raise NoLimitCycleError(bracket)

    def gain(theta: float) -> float:
        b = apex_map(np.array([[xdot, y]]), np.array([[theta, 0.0, 0.0]]), params, parallel=False)
        if not b.ok[0]:
            raise NoLimitCycleError(f"step failed at theta={theta} on the fast path")
        return float(b.next_states[0, 0]) - xdot

    return float(brentq(gain, bracket[0], bracket[1], xtol=1e-12, rtol=1e-12))
