"""Dynamic similarity (issue 31): a robot related to the paper's by a change of units is the same hopper, so
every dimensionless figure computed for it must equal the paper's: theta* of corresponding limit cycles, the
table's MCOT, feasibility and V before and after each step, one reference step mapped. The scaled robot is
neither the paper's nor the SMALL preset: lam = 2.3, mu = 7.0 (a 560 kg hopper on a 2.3 m leg)."""

import math

import numpy as np
import pytest

from workers.model import find_limit_cycle
from workers.model.reference import step_reference
from workers.model.robot import PAPER, SMALL, Units, map_state
from workers.reference_data import PAPER_FIXED_POINTS, PAPER_GRID
from workers.trajopt import OptimiseSettings, solve_initial_conditions

LAM, MU = 2.3, 7.0
BIG = PAPER.scaled(LAM, MU, "big")
UNITS = Units(LAM, MU)
#: fixed points across the box: slow and low, the paper's middle, fast and high, fast and low
ACROSS_THE_BOX = [(1.0, 1.2), (3.0, 1.5), (5.5, 1.8), (6.5, 1.1)]


def test_the_solvers_units_follow_the_robot():
    # the paper's numbers exactly, and the image's in its own units (independent arithmetic: 1.25 m g, sqrt(l0/g))
    assert PAPER.force_unit == 1000.0 and PAPER.dt == 1.25e-3
    assert OptimiseSettings.for_robot(PAPER).u_scale.tolist() == [1.0, 1000.0, 1000.0]
    assert OptimiseSettings.for_robot(PAPER).dt == 1.25e-3
    s = OptimiseSettings.for_robot(BIG)
    assert s.u_scale.tolist() == pytest.approx([1.0, 1.25 * 560.0 * 10.0, 1.25 * 560.0 * 10.0], rel=1e-15)
    assert s.dt == pytest.approx(1.25e-3 * math.sqrt(2.3), rel=1e-15)
    assert s.bounds.p_c[1] / s.u_scale[1] == pytest.approx(10.0, rel=1e-15)  # 10 force units, as the paper's


@pytest.mark.parametrize("fixed_point", ACROSS_THE_BOX)
def test_limit_cycles_theta_star_agree(fixed_point):
    a = find_limit_cycle(*fixed_point, PAPER.params)
    b = find_limit_cycle(*UNITS.state(fixed_point), BIG.params)
    assert abs(b.theta - a.theta) < 1e-8
    # the image's cycle is a cycle of the image (its one-step error is tiny in its own units)
    assert b.error < 1e-9 * LAM


def test_a_robot_that_is_not_similar_has_other_cycles():
    # the comparison has teeth: the same leg and mass with a 10 % stiffer spring moves theta* by far more than 1e-8
    from dataclasses import replace

    stiff = replace(BIG.params, k=BIG.params.k * 1.1)
    a = find_limit_cycle(*ACROSS_THE_BOX[1], PAPER.params)
    b = find_limit_cycle(*UNITS.state(ACROSS_THE_BOX[1]), stiff)
    assert abs(b.theta - a.theta) > 1e-4


def _table(robot, fixed_point):
    """The paper's 5 x 21 grid of a fixed point of `robot` through the job's solve path: what fanout.solve_chunk
    does in a Ray task (settings through their stored form, one chunk, warm starts), without the Ray runtime."""
    settings = OptimiseSettings.from_dict(OptimiseSettings.for_robot(robot).as_dict())
    theta_star = find_limit_cycle(*fixed_point, robot.params).theta
    ic = settings.lyapunov.evenly_spaced_grid(fixed_point, *PAPER_GRID)
    rows = solve_initial_conditions(fixed_point, theta_star, ic.states, settings, list(range(len(ic))), ic.ic_level,
                                    ic.angle_index)
    return ic.states, [r.as_dict() for r in rows]


# (5.0, 1.4) among them: with the paper's 1 kN as the image's force unit its MCOT differs by 4e-6 and its foot
# angles by 2e-4 rad (measured), so the test fails when the solver's scaling does not follow the robot.
@pytest.mark.parametrize("fixed_point", [PAPER_FIXED_POINTS[0], PAPER_FIXED_POINTS[2], PAPER_FIXED_POINTS[5]])
def test_the_table_agrees_row_by_row(fixed_point):
    xa, rows_a = _table(PAPER, fixed_point)
    xb, rows_b = _table(BIG, UNITS.state(fixed_point))
    assert len(rows_a) == len(rows_b) == PAPER_GRID[0] * PAPER_GRID[1]
    # the image's grid is the paper's grid in its units
    np.testing.assert_allclose(xb / [UNITS.speed, UNITS.length], xa, rtol=1e-14, atol=1e-14)
    feasible = 0
    for a, b in zip(rows_a, rows_b):
        assert a["feasible"] == b["feasible"], (a["message"], b["message"])
        assert b["v_k"] == pytest.approx(a["v_k"], rel=1e-6, abs=1e-12)
        if not a["feasible"]:
            continue
        feasible += 1
        assert b["step_mcot"] == pytest.approx(a["step_mcot"], rel=1e-6)
        assert b["v_next"] == pytest.approx(a["v_next"], rel=1e-6, abs=1e-9)
        # the control itself maps: the angle kept, the forces mu times (within the solver's tolerance)
        assert b["theta"] == pytest.approx(a["theta"], abs=1e-5)
        assert b["p_c"] / MU == pytest.approx(a["p_c"], abs=1e-2)
        assert b["p_r"] / MU == pytest.approx(a["p_r"], abs=1e-2)
        assert b["next_xdot"] / UNITS.speed == pytest.approx(a["next_xdot"], abs=1e-6)
        assert b["next_y"] / UNITS.length == pytest.approx(a["next_y"], abs=1e-6)
    assert feasible >= 80  # the comparison covers the solved rows, not only the failures


def test_one_reference_step_of_the_image_is_the_papers_table_row_mapped(paper_table):
    # independent truth: the paper authors' table, each row's state and control mapped onto the image
    rows = range(3, 735, 49)
    for i in rows:
        x = (paper_table["xdot"][i], paper_table["y"][i])
        u = (paper_table["theta"][i], paper_table["p_c"][i], paper_table["p_r"][i])
        status, v = step_reference(*UNITS.state(x), *UNITS.control(u), BIG.params)
        assert status == 0
        assert v["next_xdot"] / UNITS.speed == pytest.approx(paper_table["next_xdot"][i], abs=1e-9)
        assert v["next_y"] / UNITS.length == pytest.approx(paper_table["next_y"][i], abs=1e-9)
        assert v["mcot"] == pytest.approx(paper_table["mcot"][i], rel=1e-6)  # the table's own precision
        # and the paper robot's own reference step, to ~1e-9: the same integration in other units
        _, w = step_reference(*x, *u, PAPER.params)
        assert v["next_xdot"] / UNITS.speed == pytest.approx(w["next_xdot"], abs=1e-10)
        assert v["next_y"] / UNITS.length == pytest.approx(w["next_y"], abs=1e-10)
        # MCOT sums the stance's energies, integrated adaptively: in other units the step sequence differs. With
        # scipy 1.17.1 the two agree within 4.3e-8 relative over all 735 rows (3.5e-9 on these), 1e-9 before.
        assert v["mcot"] == pytest.approx(w["mcot"], rel=1e-7)
        assert v["distance"] / UNITS.length == pytest.approx(w["distance"], rel=1e-9)


def test_map_state_is_the_units_of_a_similar_pair():
    for robot, lam in ((BIG, LAM), (SMALL, 0.5)):
        for x in ACROSS_THE_BOX:
            assert map_state(x, PAPER, robot) == pytest.approx(Units(lam, 1.0).state(x), rel=1e-15)
    assert map_state((3.0, 1.5), PAPER, PAPER) == (3.0, 1.5)
