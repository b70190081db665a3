"""Fast path of the apex-to-apex map: numba-compiled fixed-step RK4 with event location.

The stance ODE is integrated relative to the foot with a fixed step ``dt``; an event
(mid-stance, take-off, the leg velocity changing sign, the ground) is located inside the
step where it happens by Illinois regula falsi on a partial RK4 step, so the event time is
as accurate as the integrator. Splitting the stance at l' = 0 matters for the energy: the
integrand sqrt((F l')^2 + eps^2) has a kink there (smoothed over ~1e-7 s only), and a
fixed-step rule that straddles a kink loses accuracy there (estimated at 1e-5 of the energy).

Everything here works on plain floats; ``workers.model.step`` validates input and wraps it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from workers.model.equations import (
    fall_to_touchdown,
    leg_velocity,
    mechanical_cost_of_transport,
    rise_to_apex,
    stance_dynamics,
)

# Output columns of the kernels (one row per trajectory).
OUT_NEXT_XDOT, OUT_NEXT_Y, OUT_E_SPRING, OUT_E_PC, OUT_E_PR, OUT_DISTANCE, OUT_MCOT, OUT_T_STANCE = range(8)
N_OUT = 8

#: Default RK4 step (s). 1.25 ms keeps the fast path within ~3e-8 of the reference on the
#: paper's range of states (bench/model.py measures it).
DEFAULT_DT = 1.25e-3

# Status codes, kept equal to workers.model.status.StepStatus (numba cannot use IntEnum here;
# tests/model/test_physics.py checks that they agree).
_OK, _APEX_BELOW_TD, _HIT_GROUND, _NO_MIDSTANCE, _NO_TAKEOFF, _NO_UPWARD = 0, 1, 2, 3, 4, 5

# Event kinds: which function of the stance state crosses zero.
EV_MIDSTANCE = 0  # vy: compression ends, P_c hands over to P_r
EV_LDOT = 1  # l': a split only, where the energy integrand has its kink
EV_TAKEOFF = 2  # l - l0: restitution ends
EV_GROUND = 3  # y: the body reached the ground


@njit(cache=True, inline="always", error_model="numpy")
def _rk4(x, y, vx, vy, es, ep, h, push, m, g, l0, k, eps):
    k1 = stance_dynamics(x, y, vx, vy, push, m, g, l0, k, eps)
    h2 = 0.5 * h
    k2 = stance_dynamics(x + h2 * k1[0], y + h2 * k1[1], vx + h2 * k1[2], vy + h2 * k1[3], push, m, g, l0, k, eps)
    k3 = stance_dynamics(x + h2 * k2[0], y + h2 * k2[1], vx + h2 * k2[2], vy + h2 * k2[3], push, m, g, l0, k, eps)
    k4 = stance_dynamics(x + h * k3[0], y + h * k3[1], vx + h * k3[2], vy + h * k3[3], push, m, g, l0, k, eps)
    h6 = h / 6.0
    return (
        x + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        y + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        vx + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        vy + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        es + h6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        ep + h6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _event_value(kind, x, y, vx, vy, l0):
    """The value of event function `kind` (EV_*) at a stance state."""
    if kind == EV_MIDSTANCE:
        return vy
    if kind == EV_LDOT:
        return leg_velocity(x, y, vx, vy)
    if kind == EV_TAKEOFF:
        return math.sqrt(x * x + y * y) - l0
    return y


@njit(cache=True, error_model="numpy")
def _locate(kind, g0, g1, h, x, y, vx, vy, es, ep, push, m, g, l0, k, eps):
    """Time tau in (0, h] where the event function crosses zero: Illinois regula falsi."""
    a, fa, b, fb = 0.0, g0, h, g1
    side = 0
    tau = b
    for _ in range(60):
        if fb == fa:
            break
        tau = (a * fb - b * fa) / (fb - fa)
        s = _rk4(x, y, vx, vy, es, ep, tau, push, m, g, l0, k, eps)
        ft = _event_value(kind, s[0], s[1], s[2], s[3], l0)
        if ft == 0.0 or (b - a) < 1e-15:
            break
        if (ft > 0.0) == (fb > 0.0):
            b, fb = tau, ft
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = tau, ft
            if side == 1:
                fb *= 0.5
            side = 1
        if abs(ft) < 1e-15:
            break
    return tau


@njit(cache=True, error_model="numpy")
def step_one(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out):
    """One apex-to-apex step; fills ``out`` (N_OUT floats) and returns a status code."""
    for j in range(N_OUT):
        out[j] = np.nan
    # Ballistic fall from the apex to touchdown (closed form).
    y_td = l0 * math.cos(theta)
    if not (yapex > y_td):
        return _APEX_BELOW_TD
    t_fall, vy = fall_to_touchdown(yapex, theta, g, l0)
    x = -l0 * math.sin(theta)
    x_td = x
    y = y_td
    vx = xdot
    es = 0.0
    ep = 0.0
    e_pc = 0.0
    phase = 0  # 0: compression (push p_c) until vy = 0; 1: restitution (push p_r) until l = l0
    push = p_c
    # The sign l' has now; a step that ends with the other sign has crossed l' = 0.
    ldot_sign = 1.0 if leg_velocity(x, y, vx, vy) >= 0.0 else -1.0
    t = 0.0
    budget = int(t_max / dt) + 1000  # full steps plus events: a hard stop, whatever the floats do
    while True:
        budget -= 1
        if t >= t_max or budget < 0:
            return _NO_MIDSTANCE if phase == 0 else _NO_TAKEOFF
        h = dt
        s = _rk4(x, y, vx, vy, es, ep, h, push, m, g, l0, k, eps)
        main_kind = EV_MIDSTANCE if phase == 0 else EV_TAKEOFF
        m0 = _event_value(main_kind, x, y, vx, vy, l0)
        m1 = _event_value(main_kind, s[0], s[1], s[2], s[3], l0)
        d1 = _event_value(EV_LDOT, s[0], s[1], s[2], s[3], l0)
        hit_main = m0 < 0.0 and m1 >= 0.0
        hit_ldot = d1 * ldot_sign < 0.0
        hit_ground = s[1] <= 0.0
        if not (hit_main or hit_ldot or hit_ground):
            x, y, vx, vy, es, ep = s
            t += h
            continue
        # The earliest event inside this step wins.
        best_tau = h + 1.0
        best = -1
        if hit_main:
            tau = _locate(main_kind, m0, m1, h, x, y, vx, vy, es, ep, push, m, g, l0, k, eps)
            if tau < best_tau:
                best_tau, best = tau, main_kind
        if hit_ldot:
            d0 = _event_value(EV_LDOT, x, y, vx, vy, l0)
            tau = _locate(EV_LDOT, d0, d1, h, x, y, vx, vy, es, ep, push, m, g, l0, k, eps)
            if tau < best_tau:
                best_tau, best = tau, EV_LDOT
        if hit_ground:
            tau = _locate(EV_GROUND, y, s[1], h, x, y, vx, vy, es, ep, push, m, g, l0, k, eps)
            if tau < best_tau:
                best_tau, best = tau, EV_GROUND
        x, y, vx, vy, es, ep = _rk4(x, y, vx, vy, es, ep, best_tau, push, m, g, l0, k, eps)
        t += best_tau
        if t > t_max:
            return _NO_MIDSTANCE if phase == 0 else _NO_TAKEOFF
        if best == EV_GROUND:
            return _HIT_GROUND
        if best == EV_LDOT:
            ldot_sign = -ldot_sign
            # On a symmetric gait l' = 0 and vy = 0 coincide: if the phase's own event has
            # already happened at this point, take it now (its sign change would be missed).
            if _event_value(main_kind, x, y, vx, vy, l0) >= 0.0:
                best = main_kind
        if best == EV_LDOT:
            continue
        if best == EV_MIDSTANCE:
            e_pc = ep
            ep = 0.0
            phase = 1
            push = p_r
            # If l' already has the other sign at mid-stance, its zero coincided with this
            # event (the kink is here): adopt the new sign, or the next step would split again.
            if _event_value(EV_LDOT, x, y, vx, vy, l0) * ldot_sign < 0.0:
                ldot_sign = -ldot_sign
        else:  # take-off
            break
    if not (vy > 0.0):
        return _NO_UPWARD
    # Ballistic rise from take-off to the next apex (closed form).
    t_rise, y_apex = rise_to_apex(y, vy, g)
    distance = xdot * t_fall + (x - x_td) + vx * t_rise
    out[OUT_NEXT_XDOT] = vx
    out[OUT_NEXT_Y] = y_apex
    out[OUT_E_SPRING] = es
    out[OUT_E_PC] = e_pc
    out[OUT_E_PR] = ep
    out[OUT_DISTANCE] = distance
    out[OUT_MCOT] = mechanical_cost_of_transport(es + e_pc + ep, m, g, distance)
    out[OUT_T_STANCE] = t
    return _OK


@njit(cache=True, error_model="numpy")
def step_batch(states, controls, params, dt, out, status):
    m, g, l0, k, eps, t_max = params[0], params[1], params[2], params[3], params[4], params[5]
    for i in range(states.shape[0]):
        status[i] = step_one(states[i, 0], states[i, 1], controls[i, 0], controls[i, 1], controls[i, 2],
                             m, g, l0, k, eps, t_max, dt, out[i])


@njit(cache=True, parallel=True, error_model="numpy")
def step_batch_parallel(states, controls, params, dt, out, status):
    m, g, l0, k, eps, t_max = params[0], params[1], params[2], params[3], params[4], params[5]
    for i in prange(states.shape[0]):
        status[i] = step_one(states[i, 0], states[i, 1], controls[i, 0], controls[i, 1], controls[i, 2],
                             m, g, l0, k, eps, t_max, dt, out[i])
