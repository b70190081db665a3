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
