"""Accurate path of the apex-to-apex map: scipy ``solve_ivp`` (DOP853, tight tolerances)
with event location. It is the truth the fast path is tested against; it is slow (ms per step).

The stance is integrated in segments, split at every event: mid-stance (vy = 0) switches the
actuator from P_c to P_r, take-off (l = l0) ends it, and l' = 0 is a split only, so that the
kink of the energy integrand never falls inside an integrator step.
"""

from __future__ import annotations

import math

import numpy as np

from workers.model.equations import (
    fall_to_touchdown,
    leg_velocity,
    mechanical_cost_of_transport,
    rise_to_apex,
    stance_dynamics,
)
from workers.model.params import HopperParams
from workers.model.status import StepStatus

_stance = stance_dynamics.py_func
_ldot = leg_velocity.py_func
_fall = fall_to_touchdown.py_func
_rise = rise_to_apex.py_func
_mcot = mechanical_cost_of_transport.py_func

RTOL = 1e-12
#: Absolute tolerance in the paper's units (m, m/s, J); another robot's is the same in its own units (state_atol).
ATOL = 1e-12
_PAPER = HopperParams()


def state_units(units: HopperParams) -> tuple[float, np.ndarray] | None:
    """(time, (length, length, speed, speed, energy, energy)): the units of a robot with the parameters `units` over
    the paper's, for the stance state (x, y, vx, vy, e_spring, e_push); None for the paper's own."""
    length = units.l0 / _PAPER.l0
    time = math.sqrt((units.l0 / units.g) / (_PAPER.l0 / _PAPER.g))
    energy = (units.m * units.g * units.l0) / (_PAPER.m * _PAPER.g * _PAPER.l0)
    if length == 1.0 and time == 1.0 and energy == 1.0:
        return None
    speed = length / time
    return time, np.array([length, length, speed, speed, energy, energy])


def state_atol(units: HopperParams, atol: float = ATOL):
    """atol (in the paper's units) for each component of the stance state of a robot with the parameters `units`,
    so a dynamically similar robot is integrated to the same relative accuracy. The scalar atol for the paper."""
    su = state_units(units)
    return atol if su is None else atol * su[1]


def covariant_first_step(rhs, t0: float, y0: np.ndarray, t_bound: float, rtol: float, atol: float,
                         su: tuple[float, np.ndarray]) -> float | None:
    """The first step solve_ivp (DOP853) would take on this segment in the paper's units, in the robot's time:
    scipy's own choice of a first step is not invariant under a change of units (it takes a power of a rate),
    and measured on a passive step of a robot 2.3 times the paper's, it alone moved the energy by 1e-8 relative
    (to 2e-12 with it). None when scipy's helper is not there (the automatic choice then)."""
    try:
        from scipy.integrate._ivp.common import select_initial_step
    except ImportError:  # pragma: no cover - a scipy that moved its helper
        return None
    time, scale = su

    def fun(tp, yp):
        return np.asarray(rhs(tp * time, yp * scale)) * (time / scale)

    yp = y0 / scale
    h = select_initial_step(fun, t0 / time, yp, t_bound / time, np.inf, fun(t0 / time, yp), 1.0, 7, rtol, atol)
    return float(h) * time


def _event(fun, direction: float):
    fun.terminal = True
    fun.direction = direction
    return fun


def below_touchdown(y: float, theta: float, l0: float) -> bool:
    """The apex at or below the touchdown height: the foot cannot reach the ground, and the reference step
    fails on this test alone, before any integration (the hybrid funnel step reads its outcome from it)."""
    return not (y > l0 * math.cos(theta))


def step_reference(xdot: float, y: float, theta: float, p_c: float, p_r: float,
                   params: HopperParams, rtol: float = RTOL, atol: float = ATOL,
                   units: HopperParams | None = None) -> tuple[StepStatus, dict]:
    """One step from the apex (xdot, y) with control (theta, p_c, p_r). atol is in the paper's units, applied in
    those of `units` (default `params`: a model-error plant passes its nominal robot's, whose units it keeps).

    Returns (status, values) where values has next_xdot, next_y, e_spring, e_pc, e_pr,
    distance, mcot, t_stance (NaN unless status is OK)."""
    from scipy.integrate import solve_ivp  # here: importing the model (a CLI that only hands a job over) skips scipy

    m, g, l0, k, eps, t_max = params.as_tuple()
    su = state_units(params if units is None else units)
    atol_paper, atol = atol, (atol if su is None else atol * su[1])
    nan = dict.fromkeys(("next_xdot", "next_y", "e_spring", "e_pc", "e_pr", "distance", "mcot", "t_stance"), math.nan)
    if below_touchdown(y, theta, l0):
        return StepStatus.APEX_BELOW_TOUCHDOWN, nan
    t_fall, vy = _fall(y, theta, g, l0)
    x_td = -l0 * math.sin(theta)
    s = np.array([x_td, l0 * math.cos(theta), xdot, vy, 0.0, 0.0])
    t = 0.0
    phase = 0
    e_pc = 0.0
    # The direction of the next zero crossing of l' that solve_ivp must watch for: upward
    # while l' < 0, downward while l' > 0 (the opposite of the sign l' has now).
    ldot_direction = 1.0 if _ldot(*s[:4]) < 0.0 else -1.0
    for _segment in range(64):  # a few segments per stance; the cap only guards against a float loop
        push = p_c if phase == 0 else p_r

        def rhs(_t, z, push=push):
            return _stance(z[0], z[1], z[2], z[3], push, m, g, l0, k, eps)

        main = _event((lambda _t, z: z[3]) if phase == 0 else (lambda _t, z: math.hypot(z[0], z[1]) - l0), 1.0)
        split = _event(lambda _t, z: _ldot(z[0], z[1], z[2], z[3]), ldot_direction)
        ground = _event(lambda _t, z: z[1], -1.0)
        first = {} if su is None else {"first_step": covariant_first_step(rhs, t, s, t_max, rtol, atol_paper, su)}
        if first.get("first_step") is None:
            first = {}
        sol = solve_ivp(rhs, (t, t_max), s, method="DOP853", rtol=rtol, atol=atol,
                        events=(main, split, ground), **first)
        if sol.status == -1:  # integration failure: treat as no completion of the phase
            return (StepStatus.NO_MIDSTANCE if phase == 0 else StepStatus.NO_TAKEOFF), nan
        hits = [(ev[0], i) for i, ev in enumerate(sol.t_events) if len(ev)]
        if not hits:
            return (StepStatus.NO_MIDSTANCE if phase == 0 else StepStatus.NO_TAKEOFF), nan
        t, which = min(hits)
        s = sol.y_events[which][0]
        if which == 2:
            return StepStatus.HIT_GROUND, nan
        if which == 1:
            ldot_direction = -ldot_direction
            # On a symmetric gait l' = 0 and vy = 0 coincide: if the phase's own event has
            # already happened at this point, take it now (its sign change would be missed).
            main_value = s[3] if phase == 0 else math.hypot(s[0], s[1]) - l0
            if main_value < 0.0:
                continue
        if phase == 0:
            e_pc, s[5], phase = s[5], 0.0, 1
            # -ldot_direction is the sign l' had; if it already has the other sign at mid-stance,
            # its zero coincided with this event: watch for the crossing after it instead.
            if _ldot(*s[:4]) * -ldot_direction < 0.0:
                ldot_direction = -ldot_direction
            continue
        break
    else:
        return (StepStatus.NO_MIDSTANCE if phase == 0 else StepStatus.NO_TAKEOFF), nan
    x, yy, vx, vy, e_spring, e_pr = s
    if not (vy > 0.0):
        return StepStatus.NO_UPWARD_VELOCITY, nan
    t_rise, y_apex = _rise(yy, vy, g)
    distance = xdot * t_fall + (x - x_td) + vx * t_rise
    return StepStatus.OK, {
        "next_xdot": vx, "next_y": y_apex, "e_spring": e_spring, "e_pc": e_pc, "e_pr": e_pr,
        "distance": distance, "mcot": _mcot(e_spring + e_pc + e_pr, m, g, distance), "t_stance": t,
    }
