"""The step on a terrain: on flat ground exactly the flat step; on a step up or down, fast and reference agree
as they do on flat ground (tests/workers/model/test_physics.py's tolerances); a step up by Delta is the flat
step from Y - Delta shifted by Delta."""

import math

import numpy as np
import pytest

from workers.model.descent import DescentStatus
from workers.model.params import DEFAULT_PARAMS
from workers.model.propagator import FastPropagator, ReferencePropagator
from workers.model.status import StepStatus
from workers.model.terrain import Terrain, flat
from workers.model.terrain_step import NO_STEP, TerrainPropagator, make_terrain_propagator

L0, G = DEFAULT_PARAMS.l0, DEFAULT_PARAMS.g
# the fast path against the reference on flat ground (test_fast_path_agrees_with_reference)
STATE_TOL, MCOT_RTOL = 1e-7, 1e-5


def _cases(rng, n, X=(0.0, 5.0), y=(1.1, 1.9)):
    states = np.c_[rng.uniform(*X, n), rng.uniform(1.0, 7.0, n), rng.uniform(*y, n)]
    controls = np.c_[rng.uniform(0.1, 0.45, n), rng.uniform(0, 1500, n), rng.uniform(0, 1500, n)]
    return states, controls


@pytest.mark.parametrize("flat_propagator,n", [(FastPropagator(), 300), (ReferencePropagator(), 12)],
                         ids=["fast", "reference"])
def test_on_flat_ground_the_step_is_the_flat_step(flat_propagator, n):
    rng = np.random.default_rng(5)
    states, controls = _cases(rng, n, y=(0.95, 1.9))  # some below touchdown: the flat model's failure too
    states[0, 0] = 0.0
    tp = TerrainPropagator(flat_propagator, flat())
    got = tp.batch(states, controls)
    want = flat_propagator.batch(states[:, 1:], controls)
    np.testing.assert_array_equal(got.step.status, want.status)
    assert want.ok.sum() >= 0.6 * n and (want.status == StepStatus.APEX_BELOW_TOUCHDOWN).any()
    ok = want.ok
    np.testing.assert_array_equal(got.next_states[ok, 1:], want.next_states[ok])  # xdot', Y' = y' exactly
    np.testing.assert_array_equal(got.mcot, want.mcot)
    np.testing.assert_array_equal(got.distance, want.distance)
    np.testing.assert_allclose(got.next_states[ok, 0] - states[ok, 0], want.distance[ok], rtol=1e-13, atol=1e-13)
    assert got.next_states[0, 0] == want.distance[0]  # from X = 0, X' is D itself
    np.testing.assert_array_equal(got.foothold[ok, 1], 0.0)
    # one step at a time gives the same
    for r in range(0, n, max(1, n // 10)):
        one = tp.propagate(states[r], controls[r])
        ref = flat_propagator.propagate(states[r, 1:], controls[r])
        assert one.kind == ref.status.name.lower() and one.ok == ref.ok
        if ref.ok:
            assert one.next_state == (states[r, 0] + ref.distance, *ref.next_state)
            assert one.mcot == ref.mcot and one.energy == ref.energy


def _riser(delta, at=1.0):
    return Terrain.from_segments([[-50.0, at, 0.0], [at, 50.0, delta]])


def _landing_on(tp, states, controls, segment):
    d = tp.batch(states, controls).descent
    return d.ok & (d.segment == segment)


@pytest.mark.parametrize("delta", [0.15, -0.15], ids=["up", "down"])
def test_fast_and_reference_agree_on_a_step(delta):
    rng = np.random.default_rng(7 if delta > 0 else 8)
    terrain = _riser(delta)
    fast, ref = make_terrain_propagator(terrain, "fast"), make_terrain_propagator(terrain, "reference")
    # apexes before the riser whose toe lands beyond it (relative apex heights in the planning box)
    states, controls = _cases(rng, 400, X=(-1.5, 1.0), y=(1.1 + max(delta, 0.0), 1.9 + min(delta, 0.0)))
    keep = np.flatnonzero(_landing_on(fast, states, controls, 1)
                          & (states[:, 0] + L0 * np.sin(controls[:, 0]) < 1.0))[:12]
    assert len(keep) == 12
    states, controls = states[keep], controls[keep]
    f, r = fast.batch(states, controls), ref.batch(states, controls)
    np.testing.assert_array_equal(f.step.status, r.step.status)
    ok = r.ok
    assert ok.sum() >= 8
    assert np.abs(f.next_states[ok] - r.next_states[ok]).max() < STATE_TOL
    assert np.abs(f.mcot[ok] / r.mcot[ok] - 1).max() < MCOT_RTOL
    np.testing.assert_array_equal(f.foothold, r.foothold)  # one descent, shared by both paths
    assert (f.foothold[:, 0] >= 1.0).all() and (f.foothold[:, 1] == delta).all()


def test_a_step_up_is_the_flat_step_from_y_minus_delta_shifted_by_delta():
    delta = 0.2
    terrain = _riser(delta, at=-10.0)  # the toe of every apex below starts and lands over the upper ground
    ref_flat = ReferencePropagator()
    tp = TerrainPropagator(ref_flat, terrain)
    rng = np.random.default_rng(13)
    states, controls = _cases(rng, 8, y=(1.1 + delta, 1.9 + delta))
    batch = tp.batch(states, controls)
    for r, (x, u) in enumerate(zip(states, controls)):
        got = tp.propagate(x, u)
        flat_step = ref_flat.propagate((x[1], x[2] - delta), u)
        assert got.ok == flat_step.ok == batch.ok[r]
        if not flat_step.ok:
            continue
        assert batch.next_states[r].tolist() == list(got.next_state) and batch.mcot[r] == got.mcot
        assert got.next_state == pytest.approx((x[0] + flat_step.distance, flat_step.next_state[0],
                                                delta + flat_step.next_state[1]), rel=1e-14, abs=1e-14)
        assert got.mcot == flat_step.mcot and got.distance == flat_step.distance
        # the foothold is where the flat model puts the foot, on the upper ground
        t_fall = math.sqrt(2.0 * (x[2] - delta - L0 * math.cos(u[0])) / G)
        assert got.foothold == pytest.approx((x[0] + x[1] * t_fall + L0 * math.sin(u[0]), delta), rel=1e-13)


def test_a_trip_and_a_miss_are_failures_with_their_reason():
    stones = Terrain.from_segments([[-5.0, 0.05, 0.0], [0.55, 1.0, 0.4], [1.0, 5.0, 0.0]])
    tp = make_terrain_propagator(stones)
    u = (0.0, 0.0, 0.0)
    missed = tp.propagate((0.1, 1.0, L0 + 0.05), u)  # the toe starts over the gap, just above its edges
    tripped = tp.propagate((-0.2, 5.0, L0 + 0.35), u)  # over the riser at x = 0.55 below its top
    below = tp.propagate((0.7, 2.0, L0 + 0.3), u)  # the toe starts inside the 0.4 m stone
    landed = tp.propagate((1.2, 2.0, L0 + 0.3), (0.2, 0.0, 0.0))
    for o, kind, word in [(missed, "missed", "gap"), (tripped, "tripped", "vertical face"),
                          (below, "apex_below_touchdown", "touchdown height")]:
        assert not o.ok and o.kind == kind and word in o.reason
        assert o.next_state is None and o.foothold is None and math.isnan(o.mcot)
    assert missed.descent.status == DescentStatus.MISSED and missed.step is None
    assert tripped.descent.status == DescentStatus.TRIPPED and tripped.descent.x == 0.55
    assert below.step.status == StepStatus.APEX_BELOW_TOUCHDOWN
    assert landed.ok and landed.kind == "ok" and landed.foothold[1] == 0.0
    # the batch says the same, row for row
    b = tp.batch([(0.1, 1.0, L0 + 0.05), (-0.2, 5.0, L0 + 0.35), (0.7, 2.0, L0 + 0.3), (1.2, 2.0, L0 + 0.3)],
                 [u, u, u, (0.2, 0.0, 0.0)])
    assert b.kinds() == ["missed", "tripped", "apex_below_touchdown", "ok"]
    assert b.reasons() == [missed.reason, tripped.reason, below.reason, landed.reason]
    np.testing.assert_array_equal(b.step.status[:3], [NO_STEP, NO_STEP, StepStatus.APEX_BELOW_TOUCHDOWN])
    np.testing.assert_array_equal(b.ok, [False, False, False, True])
    assert b.next_states[3].tolist() == list(landed.next_state)
    assert np.isnan(b.next_states[:3]).all() and np.isnan(b.foothold[:3]).all()


def test_bad_input_is_refused():
    tp = make_terrain_propagator(flat())
    with pytest.raises(ValueError, match=r"\(X, xdot, Y\)"):
        tp.propagate((1.0, 1.3), (0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        tp.batch(np.zeros((3, 2)), np.zeros((3, 3)))
