"""The descent from an apex to the ground on a terrain: where and when the toe lands, or why it does not.

From the apex state (X, xdot, Y) (X, Y: the body's position, Y above the datum; the vertical velocity is 0
at an apex) the leg is held at the touchdown angle theta (the paper's massless leg), so the toe flies the
body's ballistic arc shifted by the leg:

    x_toe(t) = X + xdot t + l0 sin(theta),    y_toe(t) = Y - g t^2 / 2 - l0 cos(theta)      (toe_position)

The terrain is solid below each segment: segment i fills [x_start_i, x_end_i] x (-inf, h_i]; over a gap
there is nothing, however deep. The toe's height falls monotonically, so the first contact is found cell by
cell (segment or gap) in the order the toe crosses them, each in closed form:

- TOUCHDOWN: the first moment the toe reaches the top of the segment under it, at the time
  t = sqrt(2 ((Y - h) - l0 cos theta) / g) (fall_time: the flat model's fall from the apex height Y - h) if
  the toe is still over that segment then, x in its closed interval (a toe on a corner has landed). The foothold is (x_toe(t), h), the relative apex height
  (the flat model's y) is Y - h.
- TRIPPED: the toe reaches the vertical face of a segment before its top: crossing into segment j at its
  near end (x_start_j moving forward, x_end_j moving backward) with y_toe < h_j. Only a higher segment has
  such a face (the toe is above the ground it leaves). Reported at the face: (its x, the toe's height).
- MISSED: while strictly over a gap between two segments, the toe goes below the height of both its
  neighbours (below min(h_left, h_right)): it is in the hole and can land on neither side. Reported at the
  moment it passes that height. A toe over a gap that meets the face of the segment ahead while still above
  the lower neighbour has TRIPPED; a toe that crosses the gap above the segment ahead lands on it as usual.
- OFF_END: the same beyond the terrain's ground (after its last segment, or before its first going back; the
  one neighbour's height): the course ended under the toe, no gap opened in it.
- TOE_BELOW_GROUND: at the apex the toe is already at or below the ground under it (y_toe(0) <= h): the
  flat model's APEX_BELOW_TOUCHDOWN (Y - h <= l0 cos theta) on that segment. Over a gap, a toe already
  below both neighbours at the apex has MISSED at t = 0.

What is not checked: only the toe meets the ground. The leg between the body and the toe, and the body, are
not checked for collisions during the descent (a leg that sweeps a corner the toe cleared is not detected),
nor is anything checked during stance or the ascent after take-off.

The kernels (numba) take the terrain as its sorted arrays (Terrain.starts, .ends, .heights);
`descend` and `descend_batch` are the entry points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.terrain import Terrain


class DescentStatus(IntEnum):
    TOUCHDOWN = 0
    TRIPPED = 1
    MISSED = 2
    TOE_BELOW_GROUND = 3
    OFF_END = 4

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    DescentStatus.TOUCHDOWN: "ok",
    DescentStatus.TRIPPED: "tripped: the toe met the vertical face of a higher segment before its top",
    DescentStatus.MISSED: "missed: the toe descended over a gap below both of its neighbours' heights",
    DescentStatus.TOE_BELOW_GROUND: "the toe is at or below the ground under it at the apex "
                                    "(apex at or below the touchdown height l0*cos(theta) above that ground)",
    DescentStatus.OFF_END: "off the end: the toe descended beyond the terrain's ground (past its last segment "
                           "or before its first)",
}

# Kernel status codes, equal to DescentStatus (tests check it).
_TOUCHDOWN, _TRIPPED, _MISSED, _TOE_BELOW, _OFF_END = 0, 1, 2, 3, 4

# Output columns: the event's x, height (the ground's for a touchdown, the toe's otherwise), time from the
# apex, the segment index (-1 for a miss or off the end), the relative apex height Y - h (NaN unless on a
# segment).
OUT_X, OUT_H, OUT_T, OUT_SEGMENT, OUT_REL_Y = range(5)
N_OUT = 5


@njit(cache=True, inline="always", error_model="numpy")
def toe_position(X, xdot, Y, theta, l0, g, t):
    """The toe at time t after the apex, the leg held at theta: (x_toe, y_toe)."""
    return X + xdot * t + l0 * math.sin(theta), Y - 0.5 * g * t * t - l0 * math.cos(theta)


@njit(cache=True, inline="always", error_model="numpy")
def fall_time(drop, g):
    """Time for a fall of `drop` (m) from rest: sqrt(2 drop / g) (0 for drop <= 0)."""
    return math.sqrt(2.0 * drop / g) if drop > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def _segment_under(x, starts, ends, heights):
    """Index of the segment under x (closed intervals; at a shared end the higher), -1 over a gap."""
    i = np.searchsorted(starts, x, side="right") - 1
    if i < 0 or x > ends[i]:
        return -1
    if i >= 1 and x <= ends[i - 1] and heights[i - 1] > heights[i]:
        return i - 1
    return i


@njit(cache=True, error_model="numpy")
def _finish(out, x, h, t, seg, rel_y, code):
    out[OUT_X] = x
    out[OUT_H] = h
    out[OUT_T] = t
    out[OUT_SEGMENT] = seg
    out[OUT_REL_Y] = rel_y
    return code


@njit(cache=True, error_model="numpy")
def descend_one(X, xdot, Y, theta, l0, g, starts, ends, heights, out):
    """The descent of one apex state over the terrain arrays; fills out (N_OUT) and returns the status code."""
    n = starts.shape[0]
    x0, y0 = toe_position(X, xdot, Y, theta, l0, g, 0.0)
    fwd = xdot > 0.0
    seg = _segment_under(x0, starts, ends, heights)
    gap = -1  # over a gap: the index of the segment after it (0..n); -1 while on a segment
    lc = l0 * math.cos(theta)
    if seg >= 0:
        if not (Y - heights[seg] > lc):  # the flat model's own test of the apex against touchdown
            return _finish(out, x0, heights[seg], 0.0, seg, Y - heights[seg], _TOE_BELOW)
    else:
        gap = np.searchsorted(starts, x0, side="right")
    t_in = 0.0
    for _ in range(2 * n + 3):  # each pass enters a new cell; there are 2n + 1 of them
        if seg >= 0:
            h = heights[seg]
            edge = ends[seg] if fwd else starts[seg]
            t_out = (edge - x0) / xdot if xdot != 0.0 else math.inf
            t_land = max(fall_time((Y - h) - lc, g), t_in)  # the flat model's fall, from Y - h
            if t_land <= t_out:
                x = min(max(x0 + xdot * t_land, starts[seg]), ends[seg])
                return _finish(out, x, h, t_land, seg, Y - h, _TOUCHDOWN)
            y_edge = y0 - 0.5 * g * t_out * t_out
            nxt = seg + 1 if fwd else seg - 1
            touching = 0 <= nxt < n and (starts[nxt] == edge if fwd else ends[nxt] == edge)
            if touching:
                if y_edge < heights[nxt]:
                    return _finish(out, edge, y_edge, t_out, nxt, math.nan, _TRIPPED)
                seg = nxt
            else:
                gap = seg + 1 if fwd else seg
                seg = -1
            t_in = t_out
        else:
            # neighbours of the gap: segment gap-1 on the left, gap on the right (where they exist)
            h_min = math.inf
            if gap >= 1:
                h_min = min(h_min, heights[gap - 1])
            if gap < n:
                h_min = min(h_min, heights[gap])
            ahead = gap if fwd else gap - 1
            if xdot != 0.0 and 0 <= ahead < n:
                edge = starts[ahead] if fwd else ends[ahead]
                t_out = (edge - x0) / xdot
            else:
                edge, t_out = math.nan, math.inf
            t_miss = max(fall_time(y0 - h_min, g), t_in)
            if t_miss < t_out:
                xm, ym = toe_position(X, xdot, Y, theta, l0, g, t_miss)
                return _finish(out, xm, ym, t_miss, -1, math.nan, _OFF_END if gap == 0 or gap == n else _MISSED)
            y_edge = y0 - 0.5 * g * t_out * t_out
            if y_edge < heights[ahead]:
                return _finish(out, edge, y_edge, t_out, ahead, math.nan, _TRIPPED)
            seg, gap, t_in = ahead, -1, t_out
    # not reachable: the last cell either way is the unbounded gap beyond the ground, where the toe always ends
    return _finish(out, math.nan, math.nan, math.nan, -1, math.nan, _OFF_END)


@njit(cache=True, error_model="numpy")
def descend_rows(states, thetas, l0, g, starts, ends, heights, out, status):
    for r in range(states.shape[0]):
        status[r] = descend_one(states[r, 0], states[r, 1], states[r, 2], thetas[r], l0, g, starts, ends, heights,
                                out[r])


@dataclass(frozen=True, slots=True)
class DescentOutcome:
    """One descent: its status, the event's x and height (for a touchdown the foothold (x, h); otherwise where
    the toe tripped, missed or ran off the end), the time from the apex (s), the segment index (-1 for a miss
    or off the end) and the relative apex height Y - h (the flat model's y; NaN unless the toe is on a segment)."""

    status: DescentStatus
    x: float
    height: float
    time: float
    segment: int
    relative_y: float

    @property
    def ok(self) -> bool:
        return self.status == DescentStatus.TOUCHDOWN

    @property
    def reason(self) -> str:
        return self.status.reason

    @property
    def foothold(self) -> tuple[float, float]:
        return (self.x, self.height)


@dataclass(frozen=True)
class DescentBatch:
    """N descents: columns as DescentOutcome's."""

    status: np.ndarray  # (N,) int8 DescentStatus codes
    x: np.ndarray
    height: np.ndarray
    time: np.ndarray
    segment: np.ndarray  # (N,) int
    relative_y: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        return self.status == DescentStatus.TOUCHDOWN

    def __len__(self) -> int:
        return len(self.status)

    def __getitem__(self, r: int) -> DescentOutcome:
        return DescentOutcome(DescentStatus(int(self.status[r])), float(self.x[r]), float(self.height[r]),
                              float(self.time[r]), int(self.segment[r]), float(self.relative_y[r]))


def _check_state(state) -> tuple[float, float, float]:
    X, xdot, Y = (float(v) for v in state)
    if not (math.isfinite(X) and math.isfinite(xdot) and math.isfinite(Y)):
        raise ValueError(f"the apex state (X, xdot, Y) must be finite, got {tuple(state)!r}")
    return X, xdot, Y


def descend(terrain: Terrain, state, theta: float, params: HopperParams = DEFAULT_PARAMS) -> DescentOutcome:
    """The descent of the apex state (X, xdot, Y) with the leg at theta over the terrain."""
    X, xdot, Y = _check_state(state)
    theta = float(theta)
    if not math.isfinite(theta):
        raise ValueError(f"theta must be finite, got {theta}")
    out = np.empty(N_OUT)
    code = descend_one(X, xdot, Y, theta, params.l0, params.g, terrain.starts, terrain.ends, terrain.heights,
                       out)
    return DescentOutcome(DescentStatus(code), float(out[OUT_X]), float(out[OUT_H]), float(out[OUT_T]),
                          int(out[OUT_SEGMENT]), float(out[OUT_REL_Y]))


def descend_batch(terrain: Terrain, states, thetas, params: HopperParams = DEFAULT_PARAMS) -> DescentBatch:
    """N descents: states (N, 3) of (X, xdot, Y), thetas (N,)."""
    s = np.ascontiguousarray(states, dtype=np.float64)
    th = np.ascontiguousarray(thetas, dtype=np.float64).reshape(-1)
    if s.ndim != 2 or s.shape[1] != 3 or th.shape[0] != s.shape[0]:
        raise ValueError(f"states must be (N, 3) and thetas (N,), got {np.shape(states)} and {np.shape(thetas)}")
    if not (np.isfinite(s).all() and np.isfinite(th).all()):
        raise ValueError("states and thetas must be finite")
    out = np.empty((s.shape[0], N_OUT))
    status = np.empty(s.shape[0], dtype=np.int8)
    descend_rows(s, th, params.l0, params.g, terrain.starts, terrain.ends, terrain.heights, out, status)
    return DescentBatch(status, out[:, OUT_X], out[:, OUT_H], out[:, OUT_T], out[:, OUT_SEGMENT].astype(np.int64),
                        out[:, OUT_REL_Y])
