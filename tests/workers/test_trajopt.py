"""The trajectory optimisation (Eqs. 5-7) on initial conditions of the paper's grid."""

import numpy as np
import pytest

from workers.model import OrbitalLyapunov, apex_map, find_limit_cycle
from workers.trajopt import Bounds, OptimiseSettings, SolveStatus, solve_initial_condition, solve_initial_conditions

SETTINGS = OptimiseSettings()


@pytest.fixture(scope="module")
def cycle_3_15():
    return find_limit_cycle(3.0, 1.5)


def _paper_rows(t, fp):
    return np.where((t["fixed_xdot"] == fp[0]) & (t["fixed_y"] == fp[1]))[0]


def test_feasible_rows_hold_with_the_reference_path_and_beat_the_paper(paper_table, cycle_3_15):
    fp = (3.0, 1.5)
    rows = _paper_rows(paper_table, fp)[21::4]  # levels > 0, a spread of angles
    L = OrbitalLyapunov()
    for i in rows:
        xk = (paper_table["xdot"][i], paper_table["y"][i])
        r = solve_initial_condition(fp, xk, cycle_3_15.theta, SETTINGS)
        assert r.feasible and r.status == "solved", r.message
        # re-simulate the stored control with the accurate path: the decay condition holds (0.1 % relative)
        ref = apex_map(xk, (r.theta, r.p_c, r.p_r), method="reference")
        v_next = L.value(ref.next_states[0], fp)
        assert v_next <= (1 - 0.9) * r.v_k * (1 + 1e-3)
        assert abs(ref.mcot[0] / r.step_mcot - 1) < 1e-5
        # bounds respected
        assert -0.5 <= r.theta <= 1 and 0 <= r.p_c <= 1e4 and 0 <= r.p_r <= 1e4
        if paper_table["snopt_exitflag"][i] == 1:
            assert r.step_mcot <= paper_table["mcot"][i] * 1.005


def test_fixed_point_row_is_the_limit_cycle(cycle_3_15):
    r = solve_initial_condition((3.0, 1.5), (3.0, 1.5), cycle_3_15.theta, SETTINGS)
    assert r.status == SolveStatus.FIXED_POINT.value and r.feasible
    assert (r.theta, r.p_c, r.p_r) == (cycle_3_15.theta, 0.0, 0.0)
    assert abs(r.step_mcot - cycle_3_15.mcot) < 1e-6 and r.v_next < 1e-12


def test_an_impossible_problem_is_a_result_not_an_exception(cycle_3_15):
    # theta pinned and no actuation: x_k+1 is fixed, and far from the fixed point
    tight = OptimiseSettings(bounds=Bounds(theta=(0.3, 0.3), p_c=(0.0, 0.0), p_r=(0.0, 0.0)))
    r = solve_initial_condition((3.0, 1.5), (3.8, 1.5), cycle_3_15.theta, tight)
    assert not r.feasible
    assert r.status in {"infeasible", "iteration_limit", "failed"}
    # infeasible only after every start and the search: the message says which
    assert "tried" in r.message and "theta*" in r.message and "a search over" in r.message and r.starts >= 1


@pytest.mark.parametrize("gradients", ["exact", "fd"])
def test_an_apex_below_the_leg_length_is_solved(gradients):
    # From y_k = 0.95 < l0 the foot must land at theta > acos(0.95) = 0.318 rad; every start at
    # theta* - 0.1 or so cannot touch down at all (the case that came back infeasible before).
    fp = (5.5, 1.25)
    lc = find_limit_cycle(*fp)
    s = OptimiseSettings(gradients=gradients)
    r = solve_initial_condition(fp, (5.5, 0.95), lc.theta, s)
    assert r.feasible and r.status == "solved", r.message
    assert np.arccos(0.95) < r.theta
    ref = apex_map((5.5, 0.95), (r.theta, r.p_c, r.p_r), method="reference")
    assert OrbitalLyapunov().value(ref.next_states[0], fp) <= 0.1 * r.v_k * (1 + 1e-3)


def test_exact_and_fd_gradients_find_the_same_optimum(cycle_3_15):
    ic = OrbitalLyapunov().evenly_spaced_grid((3.0, 1.5), 3, 7)
    a = solve_initial_conditions((3.0, 1.5), cycle_3_15.theta, ic.states, OptimiseSettings(gradients="exact"))
    b = solve_initial_conditions((3.0, 1.5), cycle_3_15.theta, ic.states, OptimiseSettings(gradients="fd"))
    for x, y in zip(a, b):
        assert x.feasible and y.feasible
        assert abs(x.step_mcot / y.step_mcot - 1) < 1e-6
    assert sum(x.nfev for x in a) < sum(y.nfev for y in b)  # one trajectory per evaluation instead of four


def test_warm_starts_reach_the_cold_optimum_in_fewer_iterations(cycle_3_15):
    ic = OrbitalLyapunov().evenly_spaced_grid((3.0, 1.5), 4, 11)
    warm = solve_initial_conditions((3.0, 1.5), cycle_3_15.theta, ic.states, SETTINGS)
    cold = solve_initial_conditions((3.0, 1.5), cycle_3_15.theta, ic.states, SETTINGS, warm_start=False)
    for w, c in zip(warm, cold):
        assert w.feasible and c.feasible and abs(w.step_mcot / c.step_mcot - 1) < 1e-6
    assert sum(w.nit for w in warm) < 0.8 * sum(c.nit for c in cold)


@pytest.mark.parametrize("bounds,message", [
    (dict(theta=(0.5, 0.1)), "theta bounds: lo 0.5 > hi 0.1"),
    (dict(p_c=(-10.0, 100.0)), "must be >= 0"),
    (dict(theta=(-2.0, 1.0)), r"inside \(-pi/2, pi/2\)"),
])
def test_bad_bounds_are_refused(bounds, message):
    with pytest.raises(ValueError, match=message):
        Bounds(**bounds)


def test_every_status_has_a_message():
    assert all(s.message for s in SolveStatus)
    assert {s for s in SolveStatus if s.success} == {SolveStatus.SOLVED, SolveStatus.FIXED_POINT}


def test_chunk_keeps_indices_and_grid_labels(cycle_3_15):
    ic = OrbitalLyapunov().evenly_spaced_grid((3.0, 1.5), 2, 3)
    out = solve_initial_conditions((3.0, 1.5), cycle_3_15.theta, ic.states[3:], SETTINGS, [3, 4, 5], ic.ic_level[3:],
                                   ic.angle_index[3:])
    assert [r.ic_index for r in out] == [3, 4, 5]
    assert [r.level for r in out] == [1.0, 1.0, 1.0] and [r.angle_index for r in out] == [0, 1, 2]


def test_settings_round_trip():
    s = OptimiseSettings(lyapunov=OrbitalLyapunov(alpha=0.5), bounds=Bounds(theta=(0.0, 0.8), p_c=(0.0, 500.0)),
                         gradients="fd")
    assert OptimiseSettings.from_dict(s.as_dict()) == s
    with pytest.raises(ValueError, match="gradients must be one of"):
        OptimiseSettings(gradients="adjoint")


@pytest.fixture(scope="module")
def whole_box_corner():
    """Rows of the whole box's fixed point (1.303, 1.2) (11 levels x 41 angles) near the ellipse's edge, where its
    infeasible rows lie: ic 273 infeasible, 234 solved from the 7th start, 277 only by a control of the search."""
    from workers.sampler import evenly_spaced_levels

    fp = (1.303030303030303, 1.2)
    L = OrbitalLyapunov()
    return fp, L.grid(fp, evenly_spaced_levels(11, L.c), 41).states, find_limit_cycle(*fp).theta


def test_the_search_skips_the_restarts_only_where_none_of_them_solves(whole_box_corner, monkeypatch):
    import workers.trajopt.solver as solver

    fp, states, theta = whole_box_corner
    gated = {i: solve_initial_condition(fp, states[i], theta, SETTINGS) for i in (273, 234, 277)}
    monkeypatch.setattr(solver, "GATE_AFTER", 99)  # every start, then the search: the solver before the gate
    every = {i: solve_initial_condition(fp, states[i], theta, SETTINGS) for i in (273, 234, 277)}
    # infeasible either way; the gated solve stopped after 3 starts and says why
    assert not gated[273].feasible and not every[273].feasible
    assert gated[273].starts == 3 < every[273].starts and "restarts left were skipped" in gated[273].message
    assert "a search over" in gated[273].message
    # rows the later starts or the search solve: the same control, to the last digit
    for i in (234, 277):
        assert gated[i].feasible and every[i].feasible, (gated[i].message, every[i].message)
        assert (gated[i].theta, gated[i].p_c, gated[i].p_r) == (every[i].theta, every[i].p_c, every[i].p_r)
        assert gated[i].starts == every[i].starts > 3


def test_the_gate_keeps_a_row_whose_search_comes_near_the_bound(monkeypatch):
    # a new user's trial: at (3, 1.02), 9 x 41 initial conditions, row 117's search came to 1.07 times the bound and
    # the 4th start solves it; with the gate at the bound itself it was reported infeasible after 3 starts
    import workers.trajopt.solver as solver
    from workers.sampler import evenly_spaced_levels

    fp = (3.0, 1.02)
    L = OrbitalLyapunov()
    x = L.grid(fp, evenly_spaced_levels(9, L.c), 41).states[117]
    theta = find_limit_cycle(*fp).theta
    gated = solve_initial_condition(fp, x, theta, SETTINGS)
    monkeypatch.setattr(solver, "GATE_AFTER", 99)
    every = solve_initial_condition(fp, x, theta, SETTINGS)
    assert every.feasible and gated.feasible, gated.message
    assert (gated.theta, gated.p_c, gated.p_r) == (every.theta, every.p_c, every.p_r)


def test_the_gates_search_is_a_subset_of_the_full_search():
    # the gate decides on a thinned grid; every control of it is one the full search tries too (search.py)
    from workers.trajopt.problem import Bounds
    from workers.trajopt.search import GATE_THIN, search_controls

    for y in (0.95, 1.02, 1.3, 1.8):
        full = {tuple(u) for u in search_controls(Bounds(), y, 1.0)}
        gate = search_controls(Bounds(), y, 1.0, GATE_THIN)
        assert 0 < len(gate) < len(full) / 4 and all(tuple(u) in full for u in gate)
