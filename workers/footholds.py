"""The touchdown angles that put the next foothold on ground, with a margin from every edge.

From the apex (X, xdot, Y) with the leg held at theta, the descent (workers.model.descent) lands the toe at
x_f(theta) = X + xdot t + l0 sin(theta), t the fall from Y - h (h the height of the segment it lands on), or
trips or misses. A touchdown angle is *admissible* when the descent touches down and the foothold lies at
least `margin` from every edge of its segment: an end where the ground does not continue at the same height
(a gap, a riser up or a drop down). The admissible set is a union of intervals of theta, each on one segment
(one h: one relative apex height Y - h for the flat model's stance).

`admissible_intervals` finds them: the predicate on a grid of GRID_POINTS angles over the bounds (one compiled
pass), each run of admissible angles on one segment an interval, its ends bisected to BISECTIONS halvings of
the grid spacing from the admissible side (an interval returned is admissible throughout, to the bisection's
resolution; a run narrower than the grid spacing may be missed: conservative). No closed form: x_f is not
monotone in theta for theta < 0, and tripping couples the segments ahead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from workers.model.descent import N_OUT, OUT_SEGMENT, OUT_X, descend_one
from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.terrain import Terrain

#: A foothold's margin from every edge, in leg lengths (0.02 m for the paper's hopper): the terrain laws' and the
#: terrain planner's steering keep it.
MARGIN_L0 = 0.02
#: Angles of the grid over the theta bounds (spacing 0.01 rad over the paper's (-0.5, 1.0)).
GRID_POINTS = 151
#: Halvings of the grid spacing at each end of an interval (0.01 / 2^24: below 1e-9 rad).
BISECTIONS = 24
#: Two touching segments whose heights differ by less than this (m) are one ground: no edge between them.
SAME_HEIGHT = 1e-9
#: Columns of an interval row: theta_lo, theta_hi, segment, height.
IV_LO, IV_HI, IV_SEGMENT, IV_HEIGHT = range(4)


def edge_margins(terrain: Terrain, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) per segment: the margin a foothold keeps from its x_start and x_end, 0 at an end where a
    touching segment continues the ground at the same height."""
    s, e, h = terrain.starts, terrain.ends, terrain.heights
    n = len(s)
    left, right = np.full(n, float(margin)), np.full(n, float(margin))
    for i in range(n - 1):
        if s[i + 1] == e[i] and abs(h[i + 1] - h[i]) < SAME_HEIGHT:
            right[i] = left[i + 1] = 0.0
    return left, right


@njit(cache=True, error_model="numpy")
def admissible_at(X, xdot, Y, theta, l0, g, starts, ends, heights, left, right, out):
    """The segment an admissible touchdown at theta lands on, -1 when theta is not admissible."""
    code = descend_one(X, xdot, Y, theta, l0, g, starts, ends, heights, out)
    if code != 0:
        return -1
    seg = int(out[OUT_SEGMENT])
    x = out[OUT_X]
    if x < starts[seg] + left[seg] or x > ends[seg] - right[seg]:
        return -1
    return seg


@njit(cache=True, error_model="numpy")
def _edge(X, xdot, Y, inside, outside, seg, l0, g, starts, ends, heights, left, right, out, rounds):
    """Bisect between an admissible angle on seg (inside) and one that is not (or is on another segment)."""
    for _ in range(rounds):
        mid = 0.5 * (inside + outside)
        if admissible_at(X, xdot, Y, mid, l0, g, starts, ends, heights, left, right, out) == seg:
            inside = mid
        else:
            outside = mid
    return inside


@njit(cache=True, error_model="numpy")
def intervals_one(X, xdot, Y, lo, hi, n, l0, g, starts, ends, heights, left, right, rounds, res):
    """The admissible intervals at one apex into res (rows of 4: lo, hi, segment, height); their number."""
    out = np.empty(N_OUT)
    count = 0
    step = (hi - lo) / (n - 1)
    prev_seg = -1
    run_lo = 0.0
    for j in range(n + 1):
        th = lo + j * step if j < n else math.nan
        seg = admissible_at(X, xdot, Y, th, l0, g, starts, ends, heights, left, right, out) if j < n else -1
        if seg != prev_seg:
            if prev_seg >= 0 and count < res.shape[0]:  # a run on prev_seg ended at angle j - 1
                end = lo + (j - 1) * step
                run_hi = end if j == n else _edge(X, xdot, Y, end, th, prev_seg, l0, g, starts, ends, heights,
                                                  left, right, out, rounds)
                res[count, 0] = run_lo
                res[count, 1] = run_hi
                res[count, 2] = prev_seg
                res[count, 3] = heights[prev_seg]
                count += 1
            if seg >= 0:  # a run on seg starts at angle j
                run_lo = th if j == 0 else _edge(X, xdot, Y, th, lo + (j - 1) * step, seg, l0, g, starts, ends,
                                                 heights, left, right, out, rounds)
            prev_seg = seg
    return count


@njit(cache=True, error_model="numpy")
def intervals_rows(states, lo, hi, n, l0, g, starts, ends, heights, left, right, rounds, res, counts):
    for r in range(states.shape[0]):
        counts[r] = intervals_one(states[r, 0], states[r, 1], states[r, 2], lo, hi, n, l0, g, starts, ends, heights,
                                  left, right, rounds, res[r])


@dataclass(frozen=True)
class Footholds:
    """The admissible touchdown angles of one terrain and margin: `intervals(state)` at one apex,
    `intervals_batch(states)` at many, `admissible(state, theta)` the predicate itself."""

    terrain: Terrain
    margin: float
    theta: tuple[float, float]
    params: HopperParams = DEFAULT_PARAMS
    grid: int = GRID_POINTS
    max_intervals: int = 32

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and self.margin >= 0.0):
            raise ValueError(f"margin must be a non-negative finite number, got {self.margin!r}")
        if self.grid < 2:
            raise ValueError(f"grid must have at least 2 angles, got {self.grid}")
        left, right = edge_margins(self.terrain, self.margin)
        object.__setattr__(self, "_left", left)
        object.__setattr__(self, "_right", right)

    def _args(self):
        t = self.terrain
        return (float(self.theta[0]), float(self.theta[1]), int(self.grid), self.params.l0, self.params.g,
                t.starts, t.ends, t.heights, self._left, self._right, BISECTIONS)

    def intervals(self, state) -> np.ndarray:
        """(k, 4) rows theta_lo, theta_hi, segment, height, in increasing theta."""
        X, xdot, Y = (float(v) for v in state)
        res = np.empty((self.max_intervals, 4))
        k = intervals_one(X, xdot, Y, *self._args(), res)
        return res[:k]

    def intervals_batch(self, states) -> tuple[np.ndarray, np.ndarray]:
        """(N, max_intervals, 4) interval rows and (N,) their counts."""
        s = np.ascontiguousarray(states, dtype=np.float64).reshape(-1, 3)
        res = np.empty((len(s), self.max_intervals, 4))
        counts = np.empty(len(s), dtype=np.int64)
        intervals_rows(s, *self._args(), res, counts)
        return res, counts

    def admissible(self, state, theta: float) -> int:
        """The segment an admissible touchdown at theta lands on, -1 when it is not admissible."""
        X, xdot, Y = (float(v) for v in state)
        t = self.terrain
        return int(admissible_at(X, xdot, Y, float(theta), self.params.l0, self.params.g, t.starts, t.ends,
                                 t.heights, self._left, self._right, np.empty(N_OUT)))


def total_width(intervals: np.ndarray) -> float:
    """The measure of a set of interval rows (rad)."""
    return float(np.sum(intervals[:, IV_HI] - intervals[:, IV_LO])) if len(intervals) else 0.0
