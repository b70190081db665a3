import numpy as np
import pytest

from workers.model import OrbitalLyapunov, grid_initial_conditions, random_initial_conditions
from workers.model.lyapunov import evenly_spaced_levels


def test_grid_reproduces_the_tables_initial_conditions(paper_table):
    t = paper_table
    fps = list(dict.fromkeys(zip(t["fixed_xdot"], t["fixed_y"])))
    assert len(fps) == 7
    for i, fp in enumerate(fps):
        ic = grid_initial_conditions(fp, evenly_spaced_levels(5, 1.0), 21)
        rows = slice(105 * i, 105 * (i + 1))
        assert len(ic) == 105
        np.testing.assert_array_equal(ic.ic_level, t["level"][rows])
        np.testing.assert_array_equal(ic.angle_index, t["angle_index"][rows])
        # The authors' s2 was 0.3 * (1 + 5e-11) (an S rounded to 8 decimals): their y is off by <= 1.5e-11.
        np.testing.assert_allclose(ic.states[:, 0], t["xdot"][rows], rtol=0, atol=1e-14)
        np.testing.assert_allclose(ic.states[:, 1], t["y"][rows], rtol=0, atol=2e-11)


def test_paper_test_grid_has_451_points(paper_policy_test):
    ic = grid_initial_conditions((7.0, 1.3), evenly_spaced_levels(11, 1.0), 41)
    assert len(ic) == 451
    keep = ic.states[:, 1] > 1.0 + 1e-12
    assert keep.sum() == 450 == len(paper_policy_test["xdot"])
    np.testing.assert_allclose(ic.states[keep], np.c_[paper_policy_test["xdot"], paper_policy_test["y"]], atol=2e-11)


def test_lyapunov_value_and_decay():
    L = OrbitalLyapunov()
    np.testing.assert_allclose(L.S, np.diag([1.0, 1 / 0.09]))
    assert L.value([3.0, 1.3], [2.0, 1.3]) == pytest.approx(1.0)
    assert L.value([2.0, 1.6], [2.0, 1.3]) == pytest.approx(1.0)
    assert L.value([2.0, 1.3], [2.0, 1.3]) == 0.0
    assert L.decay_bound(0.5) == pytest.approx(0.05)
    # the grid lies on the level sets it names
    ic = L.evenly_spaced_grid((4.0, 1.4))
    np.testing.assert_allclose(L.value(ic.states, (4.0, 1.4)), ic.ic_level, atol=1e-12)


def test_random_samples_are_seeded_and_inside_the_ellipse():
    a = random_initial_conditions((3.0, 1.5), 2000, seed=7)
    b = random_initial_conditions((3.0, 1.5), 2000, seed=7)
    c = random_initial_conditions((3.0, 1.5), 2000, seed=8)
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.array_equal(a.states, c.states)
    v = OrbitalLyapunov().value(a.states, (3.0, 1.5))
    assert v.max() <= 1.0
    # uniform by area: the share inside V <= 1/4 is 1/4
    assert abs((v <= 0.25).mean() - 0.25) < 0.03


def test_bad_lyapunov_parameters():
    with pytest.raises(ValueError, match="alpha"):
        OrbitalLyapunov(alpha=1.5)
