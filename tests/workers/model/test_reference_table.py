"""Every row of the paper authors' training table, re-simulated with both paths."""

import numpy as np
import pytest

from workers.model import apex_map
from workers.model.robot import PAPER, similarity


def _xu(t):
    return np.c_[t["xdot"], t["y"]], np.c_[t["theta"], t["p_c"], t["p_r"]]


@pytest.mark.parametrize("robot", [PAPER, PAPER.scaled(2.3, 7.0, "big")], ids=lambda r: r.name)
@pytest.mark.parametrize("method,energy_rtol", [("fast", 1e-5), ("reference", 1e-6)])
def test_every_row_of_the_paper_table(paper_table, method, energy_rtol, robot):
    # for a robot similar to the paper's, the table's rows in its units (issue 31), compared back in the paper's
    un = similarity(PAPER, robot)
    x, u = _xu(paper_table)
    assert len(x) == 735
    b = apex_map(x * [un.speed, un.length], u * [1.0, un.force, un.force], robot.params, method=method)
    assert b.ok.all(), b.reasons()
    np.testing.assert_allclose(b.next_states[:, 0] / un.speed, paper_table["next_xdot"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(b.next_states[:, 1] / un.length, paper_table["next_y"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(b.mcot, paper_table["mcot"], rtol=1e-6, atol=0)
    np.testing.assert_allclose(b.distance / un.length, paper_table["distance"], rtol=1e-7)
    # The energy terms: the actuator terms are ~1e-3 J when idle (eps * time), hence the atol.
    np.testing.assert_allclose(b.e_spring / un.energy, paper_table["e_spring"], rtol=energy_rtol)
    np.testing.assert_allclose(b.e_pc / un.energy, paper_table["e_pc"], rtol=energy_rtol, atol=1e-8)
    np.testing.assert_allclose(b.e_pr / un.energy, paper_table["e_pr"], rtol=energy_rtol, atol=1e-8)


def test_reference_path_reproduces_the_table_to_its_precision(paper_table):
    # The README of shared/reference: a correct model reproduces next states to ~1e-10.
    x, u = _xu(paper_table)
    sel = slice(0, 735, 7)
    b = apex_map(x[sel], u[sel], method="reference")
    assert np.abs(b.next_states[:, 0] - paper_table["next_xdot"][sel]).max() < 1e-10
    assert np.abs(b.next_states[:, 1] - paper_table["next_y"][sel]).max() < 1e-10
