"""The hybrid funnel step (workers/funnel_steps.py): the fast path's error within its bound on funnel states,
the states it re-simulates, and outcomes equal to the all-reference verification's."""

import dataclasses

import numpy as np
import pytest

from workers.funnel_steps import (FAST_STEP_ERROR, StepErrors, decision_margin, funnel_step, thresholds,
                                  v_next_error_bound)
from workers.funnels import funnel_condition, funnel_samples, verify_funnel
from workers.model import OrbitalLyapunov, apex_map
from workers.model.robot import PAPER, SMALL, similarity
from workers.model.status import StepStatus

L = OrbitalLyapunov()
#: Fixed points over the dense table's range (y = 1.2 holds states from which the leg cannot touch down).
POINTS = [(1.0, 1.2), (7.0, 1.2), (3.0, 1.5), (5.0, 1.8), (2.0, 1.3)]


def funnel_cases(robot, n_per_point: int, seed: int, c: float = 1.0):
    """States sampled as a funnel samples them (in V <= c of each of POINTS) and controls over the range a
    fitted policy gives there (theta 0-0.4, pushes up to 3 kN), all in the robot's units."""
    units = similarity(PAPER, robot)
    rng = np.random.default_rng(seed)
    lyap = robot.lyapunov(c=c)
    xs, xis = [], []
    for j, p in enumerate(POINTS):
        x_i = np.array(units.state(p))
        xs.append(funnel_samples(x_i, c, n_per_point, seed + j, lyap))
        xis.append(np.tile(x_i, (n_per_point, 1)))
    x, x_i = np.concatenate(xs), np.concatenate(xis)
    u = np.c_[rng.uniform(0.0, 0.4, len(x)), rng.uniform(0, 3000, len(x)) * units.force,
              rng.uniform(0, 3000, len(x)) * units.force]
    return x, x_i, u, lyap


@pytest.mark.parametrize("robot,c", [(PAPER, 1.0), (SMALL, 1.0), (PAPER, 4.0)], ids=["paper", "small", "paper-V4"])
def test_the_fast_paths_error_is_within_its_bound_on_funnel_states(robot, c):
    # V <= 4: where the online controller's funnels are sampled
    x, x_i, u, lyap = funnel_cases(robot, 80, seed=3, c=c)
    p = robot.params
    fast, ref = apex_map(x, u, p, parallel=False), apex_map(x, u, p, method="reference", parallel=False)
    # the same statuses, failures of several kinds among them (the hybrid re-simulates every fast failure)
    np.testing.assert_array_equal(fast.status, ref.status)
    kinds = {StepStatus(int(s)) for s in ref.status}
    assert {StepStatus.OK, StepStatus.APEX_BELOW_TOUCHDOWN, StepStatus.HIT_GROUND} <= kinds, kinds
    ok = ref.ok
    assert ok.sum() > 300
    errors = StepErrors.of(p)
    d = np.abs(fast.next_states[ok] - ref.next_states[ok])
    assert d[:, 0].max() < errors.speed and d[:, 1].max() < errors.length
    assert np.abs(fast.t_stance[ok] - ref.t_stance[ok]).max() < errors.time
    # V_k+1's bound holds on every state, and is not loose by orders of magnitude beyond FAST_STEP_ERROR's room
    v_fast = lyap.value(fast.next_states[ok], x_i[ok])
    v_ref = lyap.value(ref.next_states[ok], x_i[ok])
    bound = np.array([v_next_error_bound(fast.next_states[ok][j:j + 1], x_i[ok][j], lyap, errors)[0]
                      for j in range(int(ok.sum()))])
    ratio = np.abs(v_fast - v_ref) / bound
    assert ratio.max() < 1.0
    assert ratio.max() > 1e-3  # the error is measured, the bound not vacuous


def test_the_error_bound_is_the_quadratic_expansion_of_v():
    x_i = np.array([3.0, 1.5])
    nxt = np.array([[3.5, 1.2]])  # a = 0.5, b = -1
    e = StepErrors(1e-3, 2e-3, 0.0)
    da, db = 1e-3 / L.s1, 2e-3 / L.s2
    expected = 2 * 0.5 * da + da**2 + 2 * 1.0 * db + db**2
    assert v_next_error_bound(nxt, x_i, L, e)[0] == pytest.approx(expected, rel=1e-9)
    # the worst corner of the error box reaches it
    worst = L.value(nxt + [[e.speed, -e.length]], x_i)[0] - L.value(nxt, x_i)[0]
    assert worst == pytest.approx(expected, rel=1e-6)
    # a robot's errors are FAST_STEP_ERROR in its own units
    small, units = StepErrors.of(SMALL.params), similarity(PAPER, SMALL)
    assert (small.speed, small.length, small.time) == pytest.approx(
        (FAST_STEP_ERROR * units.speed, FAST_STEP_ERROR * units.length, FAST_STEP_ERROR * units.time), rel=1e-12)
    assert StepErrors.of(PAPER.params) == StepErrors(FAST_STEP_ERROR, FAST_STEP_ERROR, FAST_STEP_ERROR)


def test_the_margin_is_to_the_nearest_threshold_in_play():
    v_k = np.array([0.5, 0.5, 0.08, 0.08])
    v_next = np.array([0.05 + 1e-9, 0.2, 0.0999, 0.0081])
    decay, floor = thresholds(v_k, L, 0.1)
    assert decay == pytest.approx([0.05, 0.05, 0.008, 0.008], abs=1e-14)
    assert np.isnan(floor[:2]).all() and (floor[2:] == 0.1).all()
    # outside the floor Eq. 7 only; inside it the floor (condition) and Eq. 7 (the strict share) both
    assert decision_margin(v_k, v_next, L, 0.1) == pytest.approx([1e-9, 0.15, 1e-4, 1e-4], rel=1e-5)


def straddling_cases(n: int, seed: int):
    """(x, u, x_i, v_k, V_fast, V_ref) of states whose fast and reference V_k+1 differ by more than 1e-12 and
    are both below V_k (so a decay threshold can be put between them)."""
    x, x_i, u, _ = funnel_cases(PAPER, n, seed=seed)
    fast, ref = apex_map(x, u, parallel=False), apex_map(x, u, method="reference", parallel=False)
    v_k = L.value(x, x_i)
    v_f, v_r = L.value(fast.next_states, x_i), L.value(ref.next_states, x_i)
    keep = ref.ok & fast.ok & (np.abs(v_f - v_r) > 1e-12) & (np.fmax(v_f, v_r) < 0.9 * v_k) & (v_k > 0.2)
    return x[keep], u[keep], x_i[keep], v_k[keep], v_f[keep], v_r[keep]


def test_the_hybrid_re_simulates_a_state_whose_threshold_lies_between_the_paths():
    x, u, x_i, v_k, v_f, v_r = straddling_cases(20, seed=5)
    assert len(x) >= 10
    for j in range(len(x)):
        # Eq. 7's threshold put halfway between the fast and the reference V_k+1: the paths decide differently
        t = 0.5 * (v_f[j] + v_r[j])
        lyap = dataclasses.replace(L, alpha=1.0 - t / v_k[j])
        one = dict(x=x[j:j + 1], u=u[j:j + 1], x_i=x_i[j], v_k=v_k[j:j + 1], lyapunov=lyap, params=PAPER.params,
                   v_floor=0.1)
        met = {m: funnel_condition(v_k[j], funnel_step(**one, method=m).v_next[0], lyap)
               for m in ("fast", "reference")}
        assert met["fast"] != met["reference"]
        hybrid = funnel_step(**one, method="hybrid")
        assert hybrid.n_reference == 1 and funnel_condition(v_k[j], hybrid.v_next[0], lyap) == met["reference"]
        assert hybrid.v_next[0] == v_r[j]
        # the same threshold 1e-3 away: the fast path decides it alone
        far = dataclasses.replace(L, alpha=1.0 - (t + 1e-3) / v_k[j])
        assert funnel_step(**{**one, "lyapunov": far}, method="hybrid").n_reference == 0


def test_the_hybrid_re_simulates_a_state_whose_floor_lies_between_the_paths():
    # inside the floor the condition is V_k+1 <= v_floor: put the floor between the paths' V_k+1
    x, x_i, u, _ = funnel_cases(PAPER, 60, seed=9, c=0.3)
    fast, ref = apex_map(x, u, parallel=False), apex_map(x, u, method="reference", parallel=False)
    v_k = L.value(x, x_i)
    v_f, v_r = L.value(fast.next_states, x_i), L.value(ref.next_states, x_i)
    j = np.flatnonzero(ref.ok & (np.abs(v_f - v_r) > 1e-12) & (np.fmin(v_f, v_r) > v_k)
                       & (np.fmin(v_f, v_r) < 0.3))[0]
    floor = 0.5 * (v_f[j] + v_r[j])
    one = dict(x=x[j:j + 1], u=u[j:j + 1], x_i=x_i[j], v_k=v_k[j:j + 1], lyapunov=L, params=PAPER.params,
               v_floor=floor)
    met = {m: bool(funnel_condition(v_k[j], funnel_step(**one, method=m).v_next[0], L, floor))
           for m in ("fast", "reference", "hybrid")}
    assert met["fast"] != met["reference"] == met["hybrid"]


def test_every_fast_failure_but_below_touchdown_is_re_simulated_and_nothing_else_far_from_a_threshold():
    x, x_i, u, _ = funnel_cases(PAPER, 200, seed=1)
    x, u, x_i = x[:200], u[:200], x_i[0]  # the states of (1, 1.2): some cannot touch down
    v_k = L.value(x, x_i)
    h = funnel_step(x, u, x_i, v_k, L, PAPER.params, v_floor=0.1)
    fast = apex_map(x, u, parallel=False)
    ref_steps = apex_map(x, u, method="reference", parallel=False)
    below = fast.status == StepStatus.APEX_BELOW_TOUCHDOWN
    other = ~fast.ok & ~below
    assert below.sum() > 0 and other.sum() > 0, (below.sum(), other.sum())
    margin = decision_margin(v_k, L.value(fast.next_states, x_i), L, 0.1)
    assert h.on_reference[other].all() and not h.on_reference[below].any()
    # the reference path fails those states the same way: the hybrid did not need to step them
    assert (ref_steps.status[below] == StepStatus.APEX_BELOW_TOUCHDOWN).all()
    assert (margin[h.on_reference & fast.ok] < 1e-4).all()  # the bound is some 1e-6 here: 1e-4 is above it
    ref = funnel_step(x, u, x_i, v_k, L, PAPER.params, method="reference", v_floor=0.1)
    assert ref.n_reference == len(x) and np.array_equal(h.ok, ref.ok)
    both = h.ok & ref.ok
    assert np.abs(h.v_next[both] - ref.v_next[both]).max() < 1e-6


def test_an_unknown_method_says_which_there_are():
    with pytest.raises(ValueError, match="hybrid, reference, fast"):
        funnel_step(np.ones((1, 2)), np.zeros((1, 3)), np.ones(2), np.ones(1), L, PAPER.params, method="rk45",
                    v_floor=0.1)


@pytest.mark.slow  # tests.fitted: a policy fitted to the paper's table (seconds), then 1,800 reference steps
def test_the_hybrid_verifies_what_the_all_reference_verification_does():
    from tests.fitted import fitted_policy

    policy = fitted_policy()
    # (2, 1.3), (3, 1.5): fixed points of the paper's table, in V <= 0.15 (the fitted policy fails from V = 0.1
    # on: c* lies near it);
    # (7, 1.2): the dense table's corner, whose ellipse holds states that cannot touch down (c* = 0 there)
    for point, c in (((2.0, 1.3), 0.15), ((3.0, 1.5), 0.15), ((7.0, 1.2), 1.0)):
        ref = verify_funnel(policy, point, n=600, c=c, method="reference")
        hyb = verify_funnel(policy, point, n=600, c=c)
        assert hyb.method == "hybrid" and ref.n_reference == 600 and hyb.n_reference < 0.2 * 600
        same = ("c_star", "n_within", "n_met_within", "lower_bound", "share_met", "share_strict")
        assert [getattr(hyb, k) for k in same] == [getattr(ref, k) for k in same], point
        assert [f[:3] for f in hyb.failures] == [f[:3] for f in ref.failures]  # the same failing states
        for a, b in zip(hyb.failures, ref.failures):
            assert (a[3] is None) == (b[3] is None) and (a[3] is None or abs(a[3] - b[3]) < 1e-6)
        if c < 1:
            assert 0 < ref.c_star < c and ref.failures


@pytest.mark.slow  # tests.fitted's policy, then 4,200 reference steps
def test_the_hybrid_gives_the_all_reference_c_star_on_every_fixed_point_of_the_paper_table():
    from tests.fitted import fitted_policy
    from workers.reference_data import PAPER_FIXED_POINTS

    policy = fitted_policy()
    # the paper's 7 fixed points, in V <= 0.15 (the quick fit fails from V = 0.1 on: in V <= 1 its c* is 0 on
    # all 7, which would not tell the paths apart); n = 600: with fewer than 299 states within it no level reaches
    # the 99 % bound, so at a funnels job's least (300) c* is c or 0
    c_stars = []
    for point in PAPER_FIXED_POINTS:
        ref = verify_funnel(policy, point, n=600, c=0.15, method="reference")
        hyb = verify_funnel(policy, point, n=600, c=0.15)
        assert hyb.n_reference < ref.n_reference == 600
        assert (hyb.c_star, hyb.n_within, hyb.n_met_within, hyb.share_met) == \
               (ref.c_star, ref.n_within, ref.n_met_within, ref.share_met), point
        c_stars.append(ref.c_star)
    assert sum(0 < c < 0.15 for c in c_stars) >= 2, c_stars  # c* decided inside the sampled level, not at its ends
