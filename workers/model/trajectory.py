"""The motion inside one apex-to-apex step, sampled in time, for drawing and animating it: the body
in the world frame (x from where the step's apex was), the foot while it is on the ground.

Flight is closed form; stance is integrated with solve_ivp from the same stance_dynamics as both
paths (compression with P_c until vy = 0, restitution with P_r until l = l0)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workers.model.equations import stance_dynamics
from workers.model.params import DEFAULT_PARAMS, HopperParams

_stance = stance_dynamics.py_func


@dataclass(frozen=True)
class StepMotion:
    t: np.ndarray  # (n,) s from the apex
    body: np.ndarray  # (n, 2) world x, y
    foot_x: np.ndarray  # (n,) world x of the foot on the ground, NaN in flight
    theta: float  # the leg's angle at touchdown (drawn in flight)
    duration: float
    next_apex_x: float


def step_motion(x0: float, state, control, params: HopperParams = DEFAULT_PARAMS, fps: float = 30.0) -> StepMotion | None:
    """The motion of one step from the apex (x0, y) with apex velocity xdot; None if it cannot happen."""
    from scipy.integrate import solve_ivp  # here, as in reference.py: importing the model skips scipy

    xdot, yapex = float(state[0]), float(state[1])
    theta, p_c, p_r = (float(v) for v in control)
    m, g, l0, k, eps = params.m, params.g, params.l0, params.k, params.eps
    y_td = l0 * math.cos(theta)
    if not yapex > y_td:
        return None
    t_fall = math.sqrt(2.0 * (yapex - y_td) / g)
    foot = x0 + xdot * t_fall + l0 * math.sin(theta)
    ts, bodies, feet = [], [], []
    for t in np.arange(0.0, t_fall, 1.0 / fps):
        ts.append(t)
        bodies.append((x0 + xdot * t, yapex - 0.5 * g * t * t))
        feet.append(np.nan)
    z = [-l0 * math.sin(theta), y_td, xdot, -g * t_fall, 0.0, 0.0]
    t = t_fall
    for push, event in ((p_c, lambda _t, s: s[3]), (p_r, lambda _t, s: math.hypot(s[0], s[1]) - l0)):
        event.terminal, event.direction = True, 1.0
        sol = solve_ivp(lambda _t, s, p=push: _stance(s[0], s[1], s[2], s[3], p, m, g, l0, k, eps), (t, t + params.t_max),
                        z, events=event, dense_output=True, rtol=1e-9, atol=1e-9)
        if not len(sol.t_events[0]):
            return None
        t_end = float(sol.t_events[0][0])
        for tt in np.arange(ts[-1] + 1.0 / fps if ts else t, t_end, 1.0 / fps):
            s = sol.sol(tt)
            ts.append(tt)
            bodies.append((foot + s[0], s[1]))
            feet.append(foot)
        z, t = list(sol.y_events[0][0]), t_end
    x, y, vx, vy = z[0], z[1], z[2], z[3]
    if not vy > 0:
        return None
    t_rise = vy / g
    for tt in np.arange(ts[-1] + 1.0 / fps, t + t_rise, 1.0 / fps):
        d = tt - t
        ts.append(tt)
        bodies.append((foot + x + vx * d, y + vy * d - 0.5 * g * d * d))
        feet.append(np.nan)
    return StepMotion(np.array(ts), np.array(bodies), np.array(feet), theta, t + t_rise, foot + x + vx * t_rise)
