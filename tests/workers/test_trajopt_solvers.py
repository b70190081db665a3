"""The two solvers of a chunk (OptimiseSettings.solver): SLSQP driven directly has scipy's minimize's iterates;
the neighbour solver loses nothing against the legacy one (today's) on the paper's whole table, in fewer
iterations, and stays beside the paper authors' table."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from workers.fanout import limit_cycle_task
from workers.jobspec import build_optimise_spec
from workers.model.lyapunov import evenly_spaced_levels
from workers.reference_data.compare import compare_with_paper
from workers.sampler import GridSampler
from workers.trajopt import DecayProblem, OptimiseSettings, solve_initial_conditions
from workers.trajopt.neighbours import neighbour_order
from workers.trajopt.slsqp import slsqp_direct, slsqp_minimize


@pytest.fixture(scope="module")
def paper_spec():
    return build_optimise_spec(sampler=GridSampler(evenly_spaced_levels(5, 1.0), 21), paper=True)


@pytest.fixture(scope="module")
def paper_tables(paper_spec):
    """The paper's 7 x 5 x 21 table solved by each solver, chunk by chunk as the job's tasks solve it."""
    cycles = {fp: limit_cycle_task(fp, paper_spec.settings["params"])["theta_star"] for fp in paper_spec.fixed_points}
    out = {}
    for solver in ("legacy", "neighbour"):
        s = dataclasses.replace(paper_spec.optimise_settings, solver=solver)
        rows = []
        for fp in paper_spec.fixed_points:
            ic = paper_spec.initial_conditions(fp)
            for start in range(0, len(ic), paper_spec.chunk_size):
                idx = list(range(start, min(start + paper_spec.chunk_size, len(ic))))
                rows += [SimpleNamespace(**r.as_dict(), fixed_xdot=fp[0], fixed_y=fp[1]) for r in
                         solve_initial_conditions(fp, cycles[fp], ic.states[idx], s, idx, ic.ic_level[idx],
                                                  ic.angle_index[idx])]
        out[solver] = rows
    return out


@pytest.mark.parametrize("gradients", ["exact", "fd"])
def test_slsqp_driven_directly_takes_minimizes_steps(gradients, paper_table):
    s = OptimiseSettings(gradients=gradients)
    rows = np.flatnonzero((paper_table["fixed_xdot"] == 3.0) & (paper_table["fixed_y"] == 1.5) &
                          (paper_table["level"] > 0))[::5]
    for i in rows:
        xk = (paper_table["xdot"][i], paper_table["y"][i])
        for z0 in (np.array([0.2, 0.0, 0.0]), np.array([0.3, 2.0, 2.0]), np.array([-0.3, 0.0, 2.0])):
            a, b = DecayProblem((3.0, 1.5), xk, s), DecayProblem((3.0, 1.5), xk, s)
            bounds = s.bounds.scaled(a.u_scale)
            ra, rb = slsqp_minimize(a, z0, bounds, s.maxiter, s.ftol), slsqp_direct(b, z0, bounds, s.maxiter, s.ftol)
            assert np.array_equal(ra.x, rb.x) and ra.nit == rb.nit and ra.status == rb.status
            assert ra.message == rb.message and a.nfev == b.nfev


def test_the_neighbour_solver_loses_no_row_of_the_paper_table(paper_tables):
    old, new = paper_tables["legacy"], paper_tables["neighbour"]
    assert [(r.fixed_xdot, r.fixed_y, r.ic_index) for r in old] == [(r.fixed_xdot, r.fixed_y, r.ic_index) for r in new]
    for a, b in zip(old, new):
        assert b.feasible or not a.feasible, (a.ic_index, b.message)
        if a.feasible and b.feasible:
            assert b.step_mcot <= a.step_mcot + 1e-6
            assert b.theta == pytest.approx(a.theta, abs=1e-4)  # the same optimum, not another one as cheap
    off = [b for b in new if b.level > 0]
    # warm starts from the neighbours moved along the solutions' slope: fewer SLSQP iterations (measured 0.76)
    assert sum(b.nit for b in off) < 0.85 * sum(a.nit for a in old if a.level > 0)


def test_the_neighbour_solvers_table_stands_beside_the_papers(paper_tables):
    old, new = compare_with_paper(paper_tables["legacy"]), compare_with_paper(paper_tables["neighbour"])
    assert new["off_fixed_point"] == 588 and new["feasible_off_fixed_point"] >= new["paper_feasible_off_fixed_point"]
    assert new["feasible_off_fixed_point"] >= old["feasible_off_fixed_point"]
    assert new["both_solved"] >= old["both_solved"] and new["mcot_within_0p5pct"] >= old["mcot_within_0p5pct"]
    assert new["mcot_ratio_max"] <= old["mcot_ratio_max"] + 1e-6


def test_neighbour_order_puts_each_grid_point_one_step_after_a_solved_one():
    fp = (3.0, 1.5)
    levels, angles = (0.25, 0.5, 0.75, 1.0), 21
    x = np.array([(fp[0] + np.sqrt(v) * np.cos(p), fp[1] + 0.3 * np.sqrt(v) * np.sin(p))
                  for v in levels for p in np.linspace(0, 2 * np.pi, angles)])
    rng = np.random.default_rng(3)
    shuffled = x[rng.permutation(len(x))]
    order = neighbour_order(shuffled, fp, np.array([1.0, 0.3]))
    assert sorted(order) == list(range(len(x)))
    y = shuffled[order] / np.array([1.0, 0.3])
    # the first on the innermost ring; each later one within the grid's larger step of one before it: the next
    # ring on its angle (sqrt(1) - sqrt(0.75) = 0.134) or the next angle on its ring (2 sqrt(V) sin(pi / 40))
    assert np.hypot(*(y[0] - np.array(fp) / np.array([1.0, 0.3]))) == pytest.approx(0.5)
    step = max(np.sqrt(0.5) - np.sqrt(0.25), 2 * np.sin(np.pi / 40) * 1.0) + 1e-9
    for k in range(1, len(y)):
        assert np.min(np.hypot(*(y[:k] - y[k]).T)) <= step


def test_the_solver_setting_reads_back_and_is_checked():
    old = OptimiseSettings().as_dict()
    del old["solver"]  # a job stored before the setting
    assert OptimiseSettings.from_dict(old).solver == "neighbour"
    legacy = OptimiseSettings(solver="legacy")
    assert OptimiseSettings.from_dict(legacy.as_dict()) == legacy
    with pytest.raises(ValueError, match="solver must be one of"):
        OptimiseSettings(solver="fast")


@pytest.mark.slow
def test_the_neighbour_solver_loses_no_row_of_the_dense_table():
    # bench/optimise.py's dense table, 40 x 105: none lost, none dearer than legacy's (measured: within 3e-9)
    from bench.solver import solve_table, table_specs

    spec = table_specs(2)["dense"]
    cycles = {fp: limit_cycle_task(fp, spec.settings["params"])["theta_star"] for fp in spec.fixed_points}
    old, _ = solve_table(spec, "legacy", cycles)
    new, _ = solve_table(spec, "neighbour", cycles)
    assert sum(b.feasible for b in new) >= sum(a.feasible for a in old)
    for a, b in zip(old, new):
        assert b.feasible or not a.feasible, (a.ic_index, b.message)
        if a.feasible and b.feasible:
            assert b.step_mcot <= a.step_mcot + 1e-6, (a.xdot, a.y, a.message, b.message)
