"""The hopper's equations, each in one function (plain floats in and out).

They are numba-compiled so the fast path inlines them; the reference path calls the
same functions' pure-Python versions (``.py_func``), so both paths share one model.
"""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True, inline="always", error_model="numpy")
def stance_dynamics(x, y, vx, vy, push, m, g, l0, k, eps):
    """Stance relative to the foot, leg force F = push + k (l0 - l) along the leg, and the
    two integrands of the step energy (paper Eq. 8): sqrt((k (l0-l) l')^2 + eps^2) for the
    spring and sqrt((push l')^2 + eps^2) for the actuator of the current phase.

    Returns (x', y', vx', vy', e_spring', e_push')."""
    l = math.sqrt(x * x + y * y)
    inv_l = 1.0 / l  # one division serves the force direction and l'
    spring = k * (l0 - l)
    f_over_ml = (spring + push) * inv_l / m
    ldot = (x * vx + y * vy) * inv_l
    de_spring = math.sqrt((spring * ldot) ** 2 + eps * eps)
    de_push = math.sqrt((push * ldot) ** 2 + eps * eps)
    return vx, vy, f_over_ml * x, f_over_ml * y - g, de_spring, de_push


@njit(cache=True, inline="always", error_model="numpy")
def leg_velocity(x, y, vx, vy):
    """l', the rate of change of the leg length."""
    return (x * vx + y * vy) / math.sqrt(x * x + y * y)


@njit(cache=True, inline="always", error_model="numpy")
def fall_to_touchdown(yapex, theta, g, l0):
    """Ballistic fall from the apex to touchdown at y = l0 cos(theta): (fall time, vy at touchdown).
    The caller checks yapex > l0 cos(theta) first."""
    t_fall = math.sqrt(2.0 * (yapex - l0 * math.cos(theta)) / g)
    return t_fall, -g * t_fall


@njit(cache=True, inline="always", error_model="numpy")
def rise_to_apex(y, vy, g):
    """Ballistic rise from take-off (vy > 0) to the next apex: (rise time, apex height)."""
    return vy / g, y + vy * vy / (2.0 * g)


@njit(cache=True, inline="always", error_model="numpy")
def mechanical_cost_of_transport(energy, m, g, distance):
    """MCOT = E / (m g D) (paper Eq. 8); infinite for a hop in place (D = 0)."""
    if distance == 0.0:
        return math.inf
    return energy / (m * g * distance)


def step_energy(mcot: float, m: float, g: float, distance: float) -> float:
    """E = MCOT m g D: a step's mechanical energy (J), the numerator of Eq. 8 recovered from its MCOT."""
    return mcot * m * g * distance


@njit(cache=True, inline="always", error_model="numpy")
def stance_dynamics_jacobian(x, y, vx, vy, push, m, g, l0, k, eps):
    """The derivatives of stance_dynamics that are not 0 or 1, for the forward sensitivities.

    x' = vx and y' = vy; the energies never feed back into the motion. Returns
    (ax_x, ax_y, ay_y, ax_p, ay_p): d(vx', vy')/d(x, y, push) (ay_x = ax_y),
    (es_x, es_y, es_vx, es_vy): d e_spring'/d(x, y, vx, vy),
    (ep_x, ep_y, ep_vx, ep_vy, ep_p): d e_push'/d(x, y, vx, vy, push)."""
    l = math.sqrt(x * x + y * y)
    inv_l = 1.0 / l
    inv_l3 = inv_l * inv_l * inv_l
    spring = k * (l0 - l)
    force = spring + push
    ldot = (x * vx + y * vy) * inv_l
    dl_x, dl_y = x * inv_l, y * inv_l  # dl/dx, dl/dy
    dld_x, dld_y = (vx - ldot * dl_x) * inv_l, (vy - ldot * dl_y) * inv_l  # dl'/dx, dl'/dy (dl'/dv = dl)
    ax_x = (-k * dl_x * dl_x + force * y * y * inv_l3) / m
    ax_y = (-k * dl_x * dl_y - force * x * y * inv_l3) / m
    ay_y = (-k * dl_y * dl_y + force * x * x * inv_l3) / m
    q = spring * ldot  # e_spring' = sqrt(q^2 + eps^2)
    qs = q / math.sqrt(q * q + eps * eps)
    r = push * ldot  # e_push' = sqrt(r^2 + eps^2)
    rs = r / math.sqrt(r * r + eps * eps)
    return (ax_x, ax_y, ay_y, dl_x / m, dl_y / m,
            qs * (-k * dl_x * ldot + spring * dld_x), qs * (-k * dl_y * ldot + spring * dld_y),
            qs * spring * dl_x, qs * spring * dl_y,
            rs * push * dld_x, rs * push * dld_y, rs * push * dl_x, rs * push * dl_y, rs * ldot)
