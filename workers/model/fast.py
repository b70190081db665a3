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
    stance_dynamics_jacobian,
)

# Output columns of the kernels (one row per trajectory).
OUT_NEXT_XDOT, OUT_NEXT_Y, OUT_E_SPRING, OUT_E_PC, OUT_E_PR, OUT_DISTANCE, OUT_MCOT, OUT_T_STANCE = range(8)
N_OUT = 8
# Rows of the gradient a kernel fills on request (d/d(theta, P_c, P_r) in its columns).
GRAD_NEXT_XDOT, GRAD_NEXT_Y, GRAD_MCOT = range(3)
N_GRAD = 3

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
def _event_gradient(kind, x, y, vx, vy, gz):
    """d(event function)/d(x, y, vx, vy) into gz (4)."""
    gz[0] = gz[1] = gz[2] = gz[3] = 0.0
    l = math.sqrt(x * x + y * y)
    if kind == EV_MIDSTANCE:
        gz[3] = 1.0
    elif kind == EV_LDOT:
        ldot = (x * vx + y * vy) / l
        gz[0] = (vx - ldot * x / l) / l
        gz[1] = (vy - ldot * y / l) / l
        gz[2] = x / l
        gz[3] = y / l
    elif kind == EV_TAKEOFF:
        gz[0] = x / l
        gz[1] = y / l
    else:
        gz[1] = 1.0


@njit(cache=True, inline="always", error_model="numpy")
def _variational(J, sx, sy, svx, svy, dpush):
    """d/dt of one column of the sensitivity (d state / d u_c), from stance_dynamics_jacobian."""
    ax_x, ax_y, ay_y, ax_p, ay_p, es_x, es_y, es_vx, es_vy, ep_x, ep_y, ep_vx, ep_vy, ep_p = J
    return (svx, svy, ax_x * sx + ax_y * sy + ax_p * dpush, ax_y * sx + ay_y * sy + ay_p * dpush,
            es_x * sx + es_y * sy + es_vx * svx + es_vy * svy,
            ep_x * sx + ep_y * sy + ep_vx * svx + ep_vy * svy + ep_p * dpush)


@njit(cache=True, error_model="numpy")
def _sensitivity_step(x, y, vx, vy, h, push, push_col, m, g, l0, k, eps, S, phi_h):
    """Forward sensitivities through one RK4 step of length h: S (6 x 3, d state / d(theta, P_c, P_r))
    becomes the derivative of the state after the step (the RK4 scheme applied to the variational
    equations: the exact derivative of the discrete step). The control enters through the push of
    the phase, column push_col. phi_h receives d(step)/dh, for a step whose length an event sets."""
    h2 = 0.5 * h
    # the stages of _rk4 and the Jacobian at each
    k1 = stance_dynamics(x, y, vx, vy, push, m, g, l0, k, eps)
    J1 = stance_dynamics_jacobian(x, y, vx, vy, push, m, g, l0, k, eps)
    x2, y2, vx2, vy2 = x + h2 * k1[0], y + h2 * k1[1], vx + h2 * k1[2], vy + h2 * k1[3]
    k2 = stance_dynamics(x2, y2, vx2, vy2, push, m, g, l0, k, eps)
    J2 = stance_dynamics_jacobian(x2, y2, vx2, vy2, push, m, g, l0, k, eps)
    x3, y3, vx3, vy3 = x + h2 * k2[0], y + h2 * k2[1], vx + h2 * k2[2], vy + h2 * k2[3]
    k3 = stance_dynamics(x3, y3, vx3, vy3, push, m, g, l0, k, eps)
    J3 = stance_dynamics_jacobian(x3, y3, vx3, vy3, push, m, g, l0, k, eps)
    x4, y4, vx4, vy4 = x + h * k3[0], y + h * k3[1], vx + h * k3[2], vy + h * k3[3]
    k4 = stance_dynamics(x4, y4, vx4, vy4, push, m, g, l0, k, eps)
    J4 = stance_dynamics_jacobian(x4, y4, vx4, vy4, push, m, g, l0, k, eps)
    h6 = h / 6.0
    for c in range(3):
        dp = 1.0 if c == push_col else 0.0
        s0, s1, s2, s3 = S[0, c], S[1, c], S[2, c], S[3, c]
        K1 = _variational(J1, s0, s1, s2, s3, dp)
        K2 = _variational(J2, s0 + h2 * K1[0], s1 + h2 * K1[1], s2 + h2 * K1[2], s3 + h2 * K1[3], dp)
        K3 = _variational(J3, s0 + h2 * K2[0], s1 + h2 * K2[1], s2 + h2 * K2[2], s3 + h2 * K2[3], dp)
        K4 = _variational(J4, s0 + h * K3[0], s1 + h * K3[1], s2 + h * K3[2], s3 + h * K3[3], dp)
        for i in range(6):
            S[i, c] += h6 * (K1[i] + 2.0 * K2[i] + 2.0 * K3[i] + K4[i])
    # d(step)/dh: the stage slopes change with h through the stage states
    d2 = _variational(J2, 0.5 * k1[0], 0.5 * k1[1], 0.5 * k1[2], 0.5 * k1[3], 0.0)
    d3 = _variational(J3, 0.5 * (k2[0] + h * d2[0]), 0.5 * (k2[1] + h * d2[1]), 0.5 * (k2[2] + h * d2[2]),
                      0.5 * (k2[3] + h * d2[3]), 0.0)
    d4 = _variational(J4, k3[0] + h * d3[0], k3[1] + h * d3[1], k3[2] + h * d3[2], k3[3] + h * d3[3], 0.0)
    for i in range(6):
        phi_h[i] = (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0 + h6 * (2.0 * d2[i] + 2.0 * d3[i] + d4[i])


@njit(cache=True, error_model="numpy")
def _project_on_event(kind, x, y, vx, vy, S, phi_h, gz):
    """The step that reached an event had a length set by the event (g(state) = 0): its derivative
    adds phi_h dh/du, with dh/du = -(g_z S) / (g_z phi_h)."""
    _event_gradient(kind, x, y, vx, vy, gz)
    denom = gz[0] * phi_h[0] + gz[1] * phi_h[1] + gz[2] * phi_h[2] + gz[3] * phi_h[3]
    if denom == 0.0:
        return
    for c in range(3):
        dh = -(gz[0] * S[0, c] + gz[1] * S[1, c] + gz[2] * S[2, c] + gz[3] * S[3, c]) / denom
        for i in range(6):
            S[i, c] += phi_h[i] * dh


def sensitivity_work():
    """Scratch arrays for the gradient (one set per thread): d(step)/dh (6), the event gradient (4)."""
    return np.empty(6), np.empty(4)


def _make_step(want_grad: bool):
    """The apex-to-apex step, compiled twice from this one source: without derivatives (the plain
    path everything calls) and with them. want_grad is a constant to numba, so the plain kernel
    carries none of the sensitivity code."""

    @njit(cache=True, error_model="numpy")
    def step(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out, grad, phi_h, gz, S):
        return _step_body(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out, want_grad, grad, phi_h,
                          gz, S)

    return step


@njit(cache=True, inline="always", error_model="numpy")
def _step_body(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out, want_grad, grad, phi_h, gz, S):
    """The apex-to-apex step, with (want_grad) or without its derivatives."""
    for j in range(N_OUT):
        out[j] = np.nan
    if want_grad:
        for i in range(N_GRAD):
            for c in range(3):
                grad[i, c] = np.nan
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
    push_col = 1  # the control the push is: P_c, then P_r
    de_pc = (0.0, 0.0, 0.0)
    if want_grad:
        # d(touchdown state)/d theta: x = -l0 sin, y = l0 cos, vy = -g t_fall with t_fall' = l0 sin / (g t_fall)
        S[0, 0] = -l0 * math.cos(theta)
        S[1, 0] = -l0 * math.sin(theta)
        S[3, 0] = -l0 * math.sin(theta) / t_fall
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
            if want_grad:
                _sensitivity_step(x, y, vx, vy, h, push, push_col, m, g, l0, k, eps, S, phi_h)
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
        if want_grad:
            _sensitivity_step(x, y, vx, vy, best_tau, push, push_col, m, g, l0, k, eps, S, phi_h)
        x, y, vx, vy, es, ep = _rk4(x, y, vx, vy, es, ep, best_tau, push, m, g, l0, k, eps)
        t += best_tau
        if want_grad and best >= 0:
            _project_on_event(best, x, y, vx, vy, S, phi_h, gz)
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
            push_col = 2
            if want_grad:
                de_pc = (S[5, 0], S[5, 1], S[5, 2])
                S[5, 0] = S[5, 1] = S[5, 2] = 0.0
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
    if want_grad:
        energy = es + e_pc + ep
        dt_fall = l0 * math.sin(theta) / (g * t_fall)
        for c in range(3):
            d_distance = S[0, c] + (vy * S[2, c] + vx * S[3, c]) / g
            if c == 0:
                d_distance += xdot * dt_fall + l0 * math.cos(theta)  # x_td = -l0 sin(theta)
            d_energy = S[4, c] + de_pc[c] + S[5, c]
            grad[GRAD_NEXT_XDOT, c] = S[2, c]
            grad[GRAD_NEXT_Y, c] = S[1, c] + vy * S[3, c] / g
            grad[GRAD_MCOT, c] = (d_energy * distance - energy * d_distance) / (m * g * distance * distance)
    return _OK


_step_plain = _make_step(False)
_step_grad = _make_step(True)
_NO_ARR1, _NO_ARR2 = np.empty(1), np.empty((1, 1))  # stand-ins the plain kernel never touches


@njit(cache=True, error_model="numpy")
def step_one(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out):
    """One apex-to-apex step; fills ``out`` (N_OUT floats) and returns a status code."""
    return _step_plain(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out, _NO_ARR2, _NO_ARR1,
                       _NO_ARR1, _NO_ARR2)


@njit(cache=True, error_model="numpy")
def step_one_with_gradient(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out, grad, phi_h, gz):
    """step_one, and grad (N_GRAD x 3) = d(next_xdot, next_y, mcot) / d(theta, P_c, P_r), exact for
    the discrete model (forward sensitivities through every RK4 step and every event location).
    grad is NaN unless the status is OK. phi_h, gz: from sensitivity_work()."""
    S = np.zeros((6, 3))
    return _step_grad(xdot, yapex, theta, p_c, p_r, m, g, l0, k, eps, t_max, dt, out, grad, phi_h, gz, S)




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
