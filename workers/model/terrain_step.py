"""One apex-to-apex step on a terrain, over any StatePropagator of the flat model (fast or reference).

The state is (X, xdot, Y): the body's horizontal position, its speed and its height above the datum, at
the apex. With the control u = (theta, P_c, P_r):

1. the descent (workers.model.descent) from (X, xdot, Y) with the leg at theta finds the foothold (x_f, h)
   on the segment under the toe, or fails (TRIPPED, MISSED, OFF_END);
2. the stance is the paper's on that foothold, in coordinates relative to it: the flat step from the apex
   (xdot, Y - h) with u gives the next apex (xdot', y') and the distance D, apex to apex (the flat step's D
   includes the fall: its body starts at -l0 sin(theta) from the foot, so X + D is measured from X);
3. the next apex is X' = X + D, Y' = h + y'.

So a step up by Delta is, for the stance, the flat step from the apex height Y - Delta, shifted by Delta,
and on the terrain `flat` (height 0 everywhere) every step is the flat propagator's, number for number.

What is not checked: only the toe's descent meets the terrain. The body and the leg during stance (a body
landing just before a riser sweeps towards it), the ascent after take-off and the body's flight are not
checked for collisions with the terrain; the next step's descent starts from wherever that apex is.

A step that cannot happen is a result with a reason, never an exception: the descent's (tripped, missed)
or the flat model's (StepStatus). A toe at or below the ground under it at the apex is the flat model's
APEX_BELOW_TOUCHDOWN on that ground (the same test, Y - h <= l0 cos theta).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workers.model.descent import DescentBatch, DescentOutcome, DescentStatus, descend, descend_batch
from workers.model.outcomes import StepBatch, StepOutcome
from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.propagator import StatePropagator, make_propagator
from workers.model.status import StepStatus
from workers.model.terrain import Terrain

#: The step status of a row whose flat step never ran (its descent tripped or missed).
NO_STEP = -1


def _kind(descent: DescentStatus, step: int) -> str:
    """The short name of an outcome: "ok", "tripped", "missed", "off the end" or the flat StepStatus's name in
    lower case."""
    if descent in (DescentStatus.TRIPPED, DescentStatus.MISSED, DescentStatus.OFF_END):
        return "off the end" if descent == DescentStatus.OFF_END else descent.name.lower()
    return StepStatus(step).name.lower()


@dataclass(frozen=True, slots=True)
class TerrainStepOutcome:
    """One step on a terrain: the next apex (X', xdot', Y') (None unless ok), the descent (foothold, time, the
    relative apex height, or why the toe did not land) and the flat step on the foothold (None when the
    descent tripped or missed)."""

    next_state: tuple[float, float, float] | None
    descent: DescentOutcome
    step: StepOutcome | None

    @property
    def ok(self) -> bool:
        return self.step is not None and self.step.ok

    @property
    def kind(self) -> str:
        return _kind(self.descent.status, NO_STEP if self.step is None else int(self.step.status))

    @property
    def reason(self) -> str:
        return self.descent.reason if self.step is None else self.step.status.reason

    @property
    def foothold(self) -> tuple[float, float] | None:
        """(x, h) of the stance's foot; None unless the toe landed."""
        return self.descent.foothold if self.descent.ok else None

    @property
    def mcot(self) -> float:
        return math.nan if self.step is None else self.step.mcot

    @property
    def distance(self) -> float:
        return math.nan if self.step is None else self.step.distance

    @property
    def energy(self) -> float:
        return math.nan if self.step is None else self.step.energy


@dataclass(frozen=True)
class TerrainStepBatch:
    """N steps on a terrain. step.status is NO_STEP (-1) where the descent tripped or missed; failed rows hold
    NaN in next_states and in the step's numbers."""

    next_states: np.ndarray  # (N, 3): X', xdot', Y'
    descent: DescentBatch
    step: StepBatch

    @property
    def ok(self) -> np.ndarray:
        return self.step.status == StepStatus.OK

    @property
    def foothold(self) -> np.ndarray:
        """(N, 2): x, h of each stance's foot; NaN where the toe did not land."""
        landed = self.descent.ok
        return np.where(landed[:, None], np.c_[self.descent.x, self.descent.height], np.nan)

    @property
    def mcot(self) -> np.ndarray:
        return self.step.mcot

    @property
    def distance(self) -> np.ndarray:
        return self.step.distance

    @property
    def energy(self) -> np.ndarray:
        """(N,) J: e_spring + e_pc + e_pr, the numerator of Eq. 8."""
        return self.step.e_spring + self.step.e_pc + self.step.e_pr

    def kinds(self) -> list[str]:
        return [_kind(DescentStatus(int(d)), int(s)) for d, s in zip(self.descent.status, self.step.status)]

    def reasons(self) -> list[str]:
        return [DescentStatus(int(d)).reason if s == NO_STEP else StepStatus(int(s)).reason
                for d, s in zip(self.descent.status, self.step.status)]

    def __len__(self) -> int:
        return len(self.next_states)


def _state3(x) -> tuple[float, float, float]:
    if len(x) != 3:
        raise ValueError(f"a terrain state is (X, xdot, Y), got {tuple(x)!r}")
    return float(x[0]), float(x[1]), float(x[2])


class TerrainPropagator:
    """propagate((X, xdot, Y), u) -> TerrainStepOutcome; batch(states (N, 3), controls (N, 3)) ->
    TerrainStepBatch. `flat` is the flat model's StatePropagator the stance is stepped with (its params are
    the robot's); `terrain` the ground."""

    def __init__(self, flat: StatePropagator, terrain: Terrain):
        self.flat = flat
        self.terrain = terrain

    @property
    def params(self) -> HopperParams:
        return self.flat.params

    @property
    def method(self) -> str:
        return self.flat.method

    def propagate(self, x, u) -> TerrainStepOutcome:
        X, xdot, Y = _state3(x)
        d = descend(self.terrain, (X, xdot, Y), float(u[0]), self.flat.params)
        if d.status == DescentStatus.TOE_BELOW_GROUND:
            return TerrainStepOutcome(None, d, StepOutcome(None, StepStatus.APEX_BELOW_TOUCHDOWN))
        if not d.ok:
            return TerrainStepOutcome(None, d, None)
        s = self.flat.propagate((xdot, d.relative_y), u)
        if not s.ok:
            return TerrainStepOutcome(None, d, s)
        return TerrainStepOutcome((X + s.distance, s.next_state[0], d.height + s.next_state[1]), d, s)

    def batch(self, states, controls, *, parallel: bool | None = None) -> TerrainStepBatch:
        x = np.ascontiguousarray(states, dtype=np.float64)
        u = np.ascontiguousarray(controls, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 3 or u.ndim != 2 or u.shape[1] != 3 or x.shape[0] != u.shape[0]:
            raise ValueError(f"states must be (N, 3) and controls (N, 3), got {x.shape} and {u.shape}")
        if not np.isfinite(u).all():
            raise ValueError("controls must be finite")
        n = x.shape[0]
        d = descend_batch(self.terrain, x, u[:, 0], self.flat.params)
        landed = np.flatnonzero(d.ok)
        nan = np.full(n, np.nan)
        status = np.full(n, NO_STEP, dtype=np.int8)
        status[d.status == DescentStatus.TOE_BELOW_GROUND] = StepStatus.APEX_BELOW_TOUCHDOWN
        cols = {k: nan.copy() for k in ("mcot", "e_spring", "e_pc", "e_pr", "distance", "t_stance")}
        flat_next = np.full((n, 2), np.nan)
        nxt = np.full((n, 3), np.nan)
        if landed.size:
            rel = np.c_[x[landed, 1], d.relative_y[landed]]
            b = self.flat.batch(rel, np.ascontiguousarray(u[landed]), parallel=parallel)
            status[landed] = b.status
            for k in cols:
                cols[k][landed] = getattr(b, k)
            flat_next[landed] = b.next_states
            rows = landed[b.ok]
            nxt[rows, 0] = x[rows, 0] + cols["distance"][rows]
            nxt[rows, 1] = flat_next[rows, 0]
            nxt[rows, 2] = d.height[rows] + flat_next[rows, 1]
        return TerrainStepBatch(nxt, d, StepBatch(next_states=flat_next, **cols, status=status))


def make_terrain_propagator(terrain: Terrain, method: str = "fast", params: HopperParams = DEFAULT_PARAMS,
                            **options) -> TerrainPropagator:
    """The terrain propagator over the flat propagator of `method` (options as make_propagator's)."""
    return TerrainPropagator(make_propagator(method, params, **options), terrain)
