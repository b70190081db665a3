"""The one step of every state a funnel samples (workers/funnels.py), on one of three paths:

    reference  solve_ivp on every state (ms each): the truth, and what every funnel was verified on before
    fast       the numba RK4 kernel on every state (µs each): what plans are made with
    hybrid     the fast path on every state, the reference path on exactly the states whose outcome the
               fast path's error could change (the default: the same outcomes as "reference")

Why the hybrid decides as the reference path does. A state's outcome is whether the step succeeds, meets the
funnel condition and meets Eq. 7 without the floor. Both thresholds are exact numbers known before stepping:
T = (1 - alpha) V_k + DECAY_ATOL and, where V_k <= v_floor, T = v_floor (V_k is computed from the sampled
state, the same on either path). The fast path's next apex state is within e_x (speed) and e_y (length) of the
reference's, component by component (FAST_STEP_ERROR in the robot's own units; measured 2e-8 on the paper's
funnels and states, tests/workers/test_funnel_steps.py checks that it holds). V is quadratic in that state: with a
= (xdot' - xdot_i) / s1 and b = (y' - y_i) / s2 from the fast step and da, db the reference's offsets from them,
|da| <= e_x / s1 and |db| <= e_y / s2, so

    |V_ref - V_fast| = |2 a da + da^2 + 2 b db + db^2| <= 2 |a| e_x / s1 + (e_x / s1)^2 + 2 |b| e_y / s2 + (e_y / s2)^2

(`v_next_error_bound`, plus 1e-12 (1 + V) for the rounding of V and T). A state whose fast V_k+1 lies farther
than that from every threshold T in play is on the same side of each on both paths: the fast path decides it.
The others go to the reference path (`decision_margin` < bound), and so do the states the paths could disagree
on succeeding at all:
- every state whose fast step failed (a reference step that succeeds might meet the condition), but for an apex
  at or below the touchdown height: the reference step fails there on its first test, before any integration,
  and that test is evaluated here on the same numbers (`fails_before_stance`: on the dense table's y = 1.2 points
  these are most of the states the reference path would otherwise step);
- a fast step that succeeded, whose V_k+1 is not above every threshold by more than the bound (a step above
  them fails every condition on both paths, whether or not the reference's succeeds), within FAST_STEP_ERROR
  of a failure the reference path could report instead: a stance within it of t_max (NO_MIDSTANCE,
  NO_TAKEOFF; the stance time is that accurate too), or a next apex within it (in length) of the leg length
  l0 or below (NO_UPWARD_VELOCITY: the take-off's vertical speed satisfies vy^2 = 2 g (y' - y_to) >=
  2 g (y' - l0), since the take-off height y_to <= l0; vy could only change sign between the paths if
  vy <= e_x, so only if y' - l0 <= e_x^2 / (2 g), far below e_y).
One disagreement is not guarded by a margin: a stance whose body grazes the ground (HIT_GROUND) on one path and
not on the other, which the fast step's output cannot show (it keeps no lowest height). The tests step thousands
of funnel states on both paths, HIT_GROUND ones among them, and find the statuses equal.

A state the reference path re-simulates carries the reference's V_k+1; the others the fast one (within the
bound of the reference's): the failing states kept with a result differ from the all-reference run's only in
those values (and, for a state above every threshold whose reference step would fail, in a number kept where
the reference keeps none), never in which states fail.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# the paths a funnel's states may be stepped on (module docstring) and the default, held by the job's spec
from workers.jobspec import DEFAULT_FUNNEL_METHOD, FUNNEL_METHODS  # noqa: F401
from workers.model import HopperParams, OrbitalLyapunov, apex_map
from workers.model.lyapunov import DECAY_ATOL
from workers.model.reference import below_touchdown, state_units
from workers.model.status import StepStatus

#: A bound on |fast - reference| of each next-apex component, in the paper's units (m/s, m; s for the stance
#: time); another robot's in its own units. The largest measured on funnels of the paper's fixed points is 2e-8
#: (tests/workers/model/test_physics.py holds the fast path to 1e-7 on the paper's range): a factor 50 of room,
#: which costs almost nothing (a state within 1e-6 of a threshold is rare).
FAST_STEP_ERROR = 1e-6
#: Slack on the V bound for the rounding of V and of the thresholds (V is of order 1).
ROUNDING_SLACK = 1e-12


@dataclass(frozen=True)
class StepErrors:
    """FAST_STEP_ERROR in the units of one robot: the next apex speed, its height, the stance time."""

    speed: float
    length: float
    time: float

    @classmethod
    def of(cls, params: HopperParams, error: float = FAST_STEP_ERROR) -> "StepErrors":
        su = state_units(params)
        if su is None:  # the paper's own units
            return cls(error, error, error)
        time, scale = su
        return cls(error * float(scale[2]), error * float(scale[0]), error * time)


def v_next_error_bound(next_states, x_i, lyapunov: OrbitalLyapunov, errors: StepErrors) -> np.ndarray:
    """The largest |V_ref - V_fast| of V(x_k+1; x_i) for a fast next state `next_states` whose components are
    within errors.speed, errors.length of the reference's (module docstring)."""
    x = np.asarray(next_states, dtype=float)
    a = np.abs(x[:, 0] - x_i[0]) / lyapunov.s1
    b = np.abs(x[:, 1] - x_i[1]) / lyapunov.s2
    da, db = errors.speed / lyapunov.s1, errors.length / lyapunov.s2
    v = a * a + b * b
    return 2.0 * a * da + da * da + 2.0 * b * db + db * db + ROUNDING_SLACK * (1.0 + v)


def thresholds(v_k, lyapunov: OrbitalLyapunov, v_floor: float) -> tuple[np.ndarray, np.ndarray]:
    """The thresholds T of V_k+1 a state's outcome depends on, (Eq. 7's, the floor's): Eq. 7's bound
    (1 - alpha) V_k + DECAY_ATOL (the condition outside the floor, the strict share everywhere) and, where
    V_k <= v_floor, the floor itself (NaN elsewhere: not in play)."""
    v_k = np.asarray(v_k, dtype=float)
    return lyapunov.decay_bound(v_k) + DECAY_ATOL, np.where(v_k > v_floor, math.nan, v_floor)


def decision_margin(v_k, v_next, lyapunov: OrbitalLyapunov, v_floor: float) -> np.ndarray:
    """The distance of V_k+1 to the nearest threshold in play (`thresholds`)."""
    decay, floor = thresholds(v_k, lyapunov, v_floor)
    v_next = np.asarray(v_next, dtype=float)
    return np.fmin(np.abs(v_next - decay), np.abs(v_next - floor))  # fmin: NaN (no floor) loses


def near_a_failure(step, params: HopperParams, errors: StepErrors) -> np.ndarray:
    """Fast steps that succeeded within the error of a failure the reference path could report instead: a stance
    near t_max, or a next apex near the leg length (module docstring). False where the step failed."""
    t_stance = np.nan_to_num(step.t_stance, nan=-np.inf)
    y_next = np.nan_to_num(step.next_states[:, 1], nan=np.inf)
    return step.ok & ((t_stance >= params.t_max - errors.time) | (y_next - params.l0 <= errors.length))


def fails_before_stance(step, x, u, params: HopperParams) -> np.ndarray:
    """Fast failures the reference path fails the same way without integrating: an apex at or below the touchdown
    height, by the reference's own test on the same numbers (reference.below_touchdown)."""
    out = np.zeros(len(x), dtype=bool)
    for j in np.flatnonzero(np.asarray(step.status) == StepStatus.APEX_BELOW_TOUCHDOWN):
        out[j] = below_touchdown(float(x[j, 1]), float(u[j, 0]), params.l0)
    return out


@dataclass(frozen=True)
class FunnelStep:
    """One step of each sampled state: V_k+1 (NaN where the step failed), whether it succeeded, and which
    states the reference path stepped (all on "reference", none on "fast")."""

    v_next: np.ndarray
    ok: np.ndarray
    on_reference: np.ndarray  # bool per state

    @property
    def n_reference(self) -> int:
        return int(self.on_reference.sum())


def funnel_step(x, u, x_i, v_k, lyapunov: OrbitalLyapunov, params: HopperParams, *, method: str = DEFAULT_FUNNEL_METHOD,
                v_floor: float, error: float = FAST_STEP_ERROR) -> FunnelStep:
    """Step the states x under controls u on `method`'s path (module docstring) and evaluate V_k+1 about x_i."""
    if method not in FUNNEL_METHODS:
        raise ValueError(f"unknown funnel method {method!r} (one of {', '.join(FUNNEL_METHODS)})")
    x, u, x_i = np.asarray(x, dtype=float), np.asarray(u, dtype=float), np.asarray(x_i, dtype=float)
    path = "fast" if method == "hybrid" else method
    step = apex_map(x, u, params, method=path, parallel=False)
    ok = np.array(step.ok, dtype=bool)
    next_states = np.array(step.next_states, dtype=float)
    on_reference = np.full(len(x), method == "reference")
    if method == "hybrid":
        errors = StepErrors.of(params, error)
        v_fast = lyapunov.value(next_states, x_i)
        bound = v_next_error_bound(next_states, x_i, lyapunov, errors)
        close = decision_margin(v_k, v_fast, lyapunov, v_floor) <= bound
        # a step above every threshold by more than the bound fails every condition on either path, whatever
        # the reference's status: only the others are guarded against a failure near the fast one's success
        could_hold = v_fast <= np.fmax(*thresholds(v_k, lyapunov, v_floor)) + bound
        on_reference = ((~ok & ~fails_before_stance(step, x, u, params)) | (ok & close)
                        | (could_hold & near_a_failure(step, params, errors)))
        j = np.flatnonzero(on_reference)
        if len(j):
            ref = apex_map(x[j], u[j], params, method="reference", parallel=False)
            ok[j] = ref.ok
            next_states[j] = ref.next_states
    v_next = np.where(ok, lyapunov.value(next_states, x_i), math.nan)
    return FunnelStep(v_next=v_next, ok=ok, on_reference=on_reference)
