"""The online solver (workers/online.py): Eqs. 5-7 solved at one measured apex state, its three tiers (the
tight decay, the paper's bound, the smallest V_k+1) and its outcome. The truth here is an independent
simulation of the step the control makes (the reference path at rtol 1e-12) and the passive cycle's control."""

import json

import numpy as np
import pytest

from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.model.reference import step_reference
from workers.online import ONLINE_DECAY, OnlineOutcome, OnlineSolver

L = OrbitalLyapunov()


def _states_in_ellipse(fp, n, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    a, r = rng.uniform(0, 2 * np.pi, n), np.sqrt(rng.uniform(0.05, 1.0, n)) * scale
    x = np.c_[fp[0] + r * L.s1 * np.cos(a), fp[1] + r * L.s2 * np.sin(a)]
    return x[x[:, 1] > DEFAULT_PARAMS.l0 + 0.02]


def test_an_online_control_meets_its_decay_on_an_independent_simulation_of_the_step():
    solver, fp = OnlineSolver(), (3.5, 1.3)
    for x in _states_in_ellipse(fp, 12):
        out = solver.solve(x, fp)
        assert out.target is OnlineOutcome.TIGHT and out.decay_met and not out.fallback
        status, v = step_reference(*x, *out.control, DEFAULT_PARAMS)
        assert status == 0
        v_ref = float(L.value(np.array([v["next_xdot"], v["next_y"]]), fp))
        # the tight target on the nominal model; the reference path agrees to the fast model's error
        assert v_ref <= ONLINE_DECAY * out.v_now * (1 + 1e-4) + 1e-9
        assert v_ref == pytest.approx(out.v_next, rel=1e-4, abs=1e-9)


def test_where_the_tight_decay_cannot_be_met_it_falls_back_to_the_papers_then_to_the_smallest_v():
    solver = OnlineSolver()
    # from a crawl at the ground towards a fast, high cycle no step gets within the bound: the fallback
    out = solver.solve((0.3, 1.05), (6.5, 1.9))
    assert out.fallback and not out.decay_met and out.v_next is not None
    assert out.v_next < 0.5 * out.v_now  # still the smallest V it found: far below where it started
    # never worse than the policy-free starts: the passive cycle's control from there is no better
    from workers.online import predict

    _, v_passive, _ = predict((0.3, 1.05), (6.5, 1.9), (solver.theta_star((6.5, 1.9)), 0.0, 0.0))
    assert v_passive is not None and out.v_next <= v_passive
    # at the fixed point itself: its own passive control
    at = solver.solve((3.5, 1.3), (3.5, 1.3))
    assert at.target is OnlineOutcome.FIXED_POINT
    assert at.control == (pytest.approx(solver.theta_star((3.5, 1.3))), 0.0, 0.0)


def test_where_only_the_papers_decay_can_be_met_the_online_solver_meets_that():
    # four ellipse units out along xdot (V = 16): no step gets to 0.01 V of that, one gets to 0.1 V
    solver, fp = OnlineSolver(), (3.0, 1.5)
    x = (fp[0] + 4 * L.s1, fp[1])
    out = solver.solve(x, fp)
    assert out.target is OnlineOutcome.PAPER and out.decay_met and not out.fallback
    status, v = step_reference(*x, *out.control, DEFAULT_PARAMS)
    assert status == 0
    v_ref = L.at((v["next_xdot"], v["next_y"]), fp)
    # the paper's bound on the reference path (to the fast model's error), and not the tight one
    assert v_ref <= (1 - L.alpha) * out.v_now * (1 + 1e-4) + 1e-9
    assert v_ref > ONLINE_DECAY * out.v_now


def test_on_a_fixed_point_without_a_cycle_the_fallback_minimises_v_without_dividing_by_zero():
    import warnings

    # (0, 1.5): standing still has no hopping cycle; V_k = 0 there, so the search's V_k+1 / V_k was 0/0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = OnlineSolver().solve((0.0, 1.5), (0.0, 1.5))
    assert out.fallback and out.v_now == 0.0 and out.v_next is not None and out.v_next < 1e-3


def test_the_outcome_is_an_enum_stored_and_answered_as_its_old_string():
    assert [o.value for o in OnlineOutcome] == ["tight", "paper", "fallback", "fixed point"]
    assert json.dumps({"t": OnlineOutcome.FIXED_POINT}) == '{"t": "fixed point"}' and OnlineOutcome("paper") == "paper"
    assert all(o.message and o.message != o.value for o in OnlineOutcome)  # each says what it means
