"""The descent against an independent truth: a fine time-stepped flight of the toe over solid blocks (segment
i fills [x_start, x_end] x (-inf, h]), classified by how the toe first enters a block (from above: touchdown;
through its side: tripped) or whether it goes below both neighbours of a gap it is over (missed)."""

import math
from dataclasses import astuple

import numpy as np
import pytest

from workers.model import descent
from workers.model.descent import DescentStatus, descend, descend_batch
from workers.model.params import DEFAULT_PARAMS
from workers.model.terrain import Terrain, flat

G, L0 = DEFAULT_PARAMS.g, DEFAULT_PARAMS.l0
DT = 1e-4


def simulate(segs, X, xdot, Y, theta, dt=DT):
    """The toe, stepped at dt (exact for constant gravity: the trapezoid on the velocity). Returns (status,
    time, x, segment, near_corner): near_corner when the toe came within a few steps of a block's corner or
    started within a few steps of the ground, where the sampled answer is not decided."""
    a = np.array(segs, dtype=float)
    s, e, h = a[:, 0], a[:, 1], a[:, 2]
    n = int(math.sqrt(2.0 * (Y + 1.0) / G) / dt) + 2  # until the toe is far below every block
    vy = -G * dt * np.arange(n)
    x = X + L0 * math.sin(theta) + xdot * dt * np.arange(n)
    y = Y - L0 * math.cos(theta) + np.concatenate([[0.0], np.cumsum(0.5 * dt * (vy[:-1] + vy[1:]))])
    over = (x[:, None] >= s) & (x[:, None] <= e)  # (samples, blocks)
    inside = over & (y[:, None] <= h)
    gap = ~over.any(axis=1)
    left = np.where(e[None, :] < x[:, None], h[None, :], np.inf)  # blocks wholly left of x
    right = np.where(s[None, :] > x[:, None], h[None, :], np.inf)
    # the neighbours: the nearest block on each side
    li = np.where(e[None, :] < x[:, None], e[None, :], -np.inf).argmax(axis=1)
    ri = np.where(s[None, :] > x[:, None], s[None, :], np.inf).argmin(axis=1)
    h_left = np.where(np.isfinite(left).any(axis=1), h[li], np.inf)
    h_right = np.where(np.isfinite(right).any(axis=1), h[ri], np.inf)
    missed = gap & (y < np.minimum(h_left, h_right))
    hit = inside.any(axis=1) | missed
    k = int(np.argmax(hit))
    assert hit[k], "the toe never met anything: the simulation is too short"
    margin = 5 * dt * max(abs(xdot), G * k * dt, 1.0)
    corners_x, corners_y = np.r_[s, e], np.r_[h, h]
    near = ((np.abs(x[: k + 1, None] - corners_x) < margin) & (np.abs(y[: k + 1, None] - corners_y) < margin)).any()
    under0 = over[0] & (np.abs(y[0] - h) < margin)
    near = bool(near or under0.any())
    if missed[k]:  # beyond every block: the terrain ended under the toe
        beyond = x[k] > e.max() or x[k] < s.min()
        return DescentStatus.OFF_END if beyond else DescentStatus.MISSED, k * dt, x[k], -1, near
    i = int(np.flatnonzero(inside[k])[np.argmax(h[inside[k]])])
    if k == 0:
        return DescentStatus.TOE_BELOW_GROUND, 0.0, x[0], i, near
    if over[k - 1, i]:  # it was above the block one step before: it came down on its top
        f = (y[k - 1] - h[i]) / (y[k - 1] - y[k])
        return DescentStatus.TOUCHDOWN, (k - 1 + f) * dt, x[k - 1] + f * (x[k] - x[k - 1]), i, near
    return DescentStatus.TRIPPED, k * dt, x[k], i, near


def random_terrain(rng):
    segs, x = [], -3.0
    for _ in range(int(rng.integers(6, 11))):
        length = rng.uniform(0.2, 1.0)
        segs.append((x, x + length, rng.uniform(-0.4, 0.4)))
        x += length + (rng.uniform(0.05, 0.6) if rng.random() < 0.4 else 0.0)
    return segs


def test_descent_agrees_with_a_time_stepped_toe():
    rng = np.random.default_rng(32)
    seen = dict.fromkeys(DescentStatus, 0)
    checked = skipped = 0
    for _ in range(25):
        segs = random_terrain(rng)
        t = Terrain.from_segments(segs)
        n = 16
        states = np.c_[rng.uniform(-3.5, segs[-1][1] - 0.5, n), rng.uniform(-2.0, 7.0, n), rng.uniform(0.9, 2.3, n)]
        states[:3, 1] = 0.0  # straight down
        thetas = rng.uniform(-0.5, 1.0, n)
        batch = descend_batch(t, states, thetas)
        for r in range(n):
            X, xdot, Y = states[r]
            status, time, x, seg, near = simulate(segs, X, xdot, Y, thetas[r])
            if near:
                skipped += 1
                continue
            got = descend(t, states[r], thetas[r])
            np.testing.assert_equal(astuple(got), astuple(batch[r]))  # NaN where NaN
            case = f"terrain {segs}, state {states[r].tolist()}, theta {thetas[r]}"
            assert got.status == status, case
            step = (abs(xdot) + 1e-9) * DT
            if status != DescentStatus.TOE_BELOW_GROUND:
                assert got.time == pytest.approx(time, abs=2 * DT), case
            if status in (DescentStatus.TOUCHDOWN, DescentStatus.TRIPPED, DescentStatus.TOE_BELOW_GROUND):
                assert got.segment == seg, case
                assert got.x == pytest.approx(x, abs=2 * step + 1e-9), case
            if status == DescentStatus.TOUCHDOWN:
                assert got.height == segs[seg][2] and got.relative_y == Y - segs[seg][2]
            seen[status] += 1
            checked += 1
    assert skipped < 0.05 * (checked + skipped)
    # every outcome happened often enough to be compared
    assert min(seen.values()) >= 10, seen


def test_kernel_codes_equal_the_enum():
    assert (descent._TOUCHDOWN, descent._TRIPPED, descent._MISSED, descent._TOE_BELOW,
            descent._OFF_END) == tuple(DescentStatus)
    assert all(s.reason for s in DescentStatus)


@pytest.mark.parametrize("xdot,theta", [(0.0, 0.0), (3.0, 0.3), (-2.0, -0.4), (6.5, 0.9)])
def test_on_flat_ground_the_toe_lands_where_the_flat_model_puts_the_foot(xdot, theta):
    X, Y = 1.7, 1.4
    d = descend(flat(), (X, xdot, Y), theta)
    t_fall = math.sqrt(2.0 * (Y - L0 * math.cos(theta)) / G)  # the flat model's fall to y = l0 cos(theta)
    assert d.ok and d.height == 0.0 and d.relative_y == Y
    assert d.time == pytest.approx(t_fall, rel=1e-14)
    assert d.x == pytest.approx(X + xdot * t_fall + L0 * math.sin(theta), rel=1e-14)


def test_the_leg_and_gravity_are_the_robots():
    from workers.model.robot import SMALL

    p = SMALL.params
    X, xdot, Y, theta = 0.3, 1.5, 0.7, 0.4
    d = descend(flat(), (X, xdot, Y), theta, p)
    t_fall = math.sqrt(2.0 * (Y - p.l0 * math.cos(theta)) / p.g)
    assert p.l0 != L0 and d.ok and d.time == pytest.approx(t_fall, rel=1e-14)
    assert d.x == pytest.approx(X + xdot * t_fall + p.l0 * math.sin(theta), rel=1e-14)
    assert descend_batch(flat(), [(X, xdot, Y)], [theta], p)[0] == d


def test_examples_of_each_outcome():
    # a riser of 0.3 m at x = 1; the toe starts at x = 0 (theta = 0), at 5 m/s it is over the riser at t = 0.2
    stair = Terrain.from_segments([[-5, 1, 0.0], [1, 5, 0.3]])
    d = descend(stair, (0.0, 5.0, L0 + 0.6), 0.0)  # 0.6 - 0.2 = 0.4 m up there: clears it, lands on top
    assert d.status == DescentStatus.TOUCHDOWN and d.segment == 1 and d.height == 0.3
    assert d.x == pytest.approx(5.0 * math.sqrt(2 * 0.3 / G)) and d.relative_y == pytest.approx(L0 + 0.3)
    d = descend(stair, (0.0, 5.0, L0 + 0.4), 0.0)  # 0.4 - 0.2 = 0.2 m up there: below the riser's top
    assert d.status == DescentStatus.TRIPPED and d.segment == 1 and d.x == 1.0
    assert d.height == pytest.approx(0.2) and d.time == pytest.approx(0.2)
    d = descend(stair, (0.0, 2.0, L0 + 0.4), 0.0)  # slower: it lands on the lower tread first
    assert d.status == DescentStatus.TOUCHDOWN and d.segment == 0
    # the same riser met backwards is a step down: no face
    d = descend(stair, (1.5, -4.0, L0 + 1.2), 0.0)
    assert d.status == DescentStatus.TOUCHDOWN and d.segment == 0
    assert d.x == pytest.approx(1.5 - 4.0 * math.sqrt(2 * 1.2 / G))
    # a 0.5 m gap between stones at 0 and 0.2: over the gap below 0 -> missed, even though moving towards
    # the higher stone whose face it would meet later
    stones = Terrain.from_segments([[-5, 0.05, 0.0], [0.55, 5, 0.2]])
    d = descend(stones, (0.1, 1.0, L0 + 0.05), 0.0)
    assert d.status == DescentStatus.MISSED and d.segment == -1
    assert d.time == pytest.approx(math.sqrt(2 * 0.05 / G)) and d.height == pytest.approx(0.0)
    # straight down over a gap: missed; beyond the terrain's last ground (or before its first): off the end
    assert descend(stones, (0.3, 0.0, 1.5), 0.0).status == DescentStatus.MISSED
    d = descend(stones, (7.0, 0.0, 1.5), 0.0)
    assert d.status == DescentStatus.OFF_END and d.segment == -1 and d.height == pytest.approx(0.2)
    assert descend(stones, (-6.0, 0.0, 1.5), 0.0).status == DescentStatus.OFF_END
    d = descend(stones, (4.8, 2.0, 1.5), 0.0)  # flies on past the end at 5 m
    assert d.status == DescentStatus.OFF_END and d.x > 5.0
    # the toe at the apex below the ground under it
    d = descend(stones, (1.0, 1.0, L0 + 0.1), 0.0)
    assert d.status == DescentStatus.TOE_BELOW_GROUND and d.segment == 1 and d.relative_y == pytest.approx(L0 - 0.1)
    # a toe crossing a gap high enough lands on the far stone
    d = descend(stones, (-0.5, 4.0, L0 + 0.6), 0.0)
    assert d.status == DescentStatus.TOUCHDOWN and d.segment == 1 and d.height == 0.2


def test_a_toe_exactly_on_a_corner_has_landed():
    # numbers exact in binary: at 4 m/s the toe is over x = 1 at t = 0.25, having fallen 0.3125 to 0.25
    t = Terrain.from_segments([[-5, 1, 0.0], [1, 5, 0.25]])
    d = descend(t, (0.0, 4.0, L0 + 0.5625), 0.0)
    assert d.status == DescentStatus.TOUCHDOWN and d.segment == 1
    assert d.x == 1.0 and d.time == 0.25


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="finite"):
        descend(flat(), (0.0, math.nan, 1.3), 0.1)
    with pytest.raises(ValueError, match="theta must be finite"):
        descend(flat(), (0.0, 1.0, 1.3), math.inf)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        descend_batch(flat(), np.zeros((4, 2)), np.zeros(4))
