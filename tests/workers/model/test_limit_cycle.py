import numpy as np
import pytest

from workers.model import NoLimitCycleError, apex_map, find_limit_cycle


def test_theta_star_of_the_paper(paper_limit_cycles):
    t = paper_limit_cycles
    for xd, y, theta in zip(t["fixed_xdot"], t["fixed_y"], t["theta_star"]):
        lc = find_limit_cycle(float(xd), float(y))
        assert abs(lc.theta - theta) < 1e-8
        assert lc.error < 1e-10
        # and the fast path agrees that it is a fixed point
        b = apex_map([xd, y], [lc.theta, 0.0, 0.0])
        assert np.abs(b.next_states[0] - [xd, y]).max() < 1e-7


def test_no_limit_cycle_is_a_clear_error():
    with pytest.raises(NoLimitCycleError, match="xdot > 0"):
        find_limit_cycle(-1.0, 1.3)
    with pytest.raises(NoLimitCycleError, match="above the touchdown height"):
        find_limit_cycle(2.0, 0.3)


def test_symmetric_gait_where_mid_stance_and_max_compression_coincide():
    # On a limit cycle vy = 0 and l' = 0 fall at the same instant; a solver that splits the
    # stance at l' = 0 first must still see mid-stance (this point once reported HIT_GROUND).
    lc = find_limit_cycle(4.428571428571429, 1.65)
    for method in ("fast", "reference"):
        b = apex_map([4.428571428571429, 1.65], [lc.theta, 0.0, 0.0], method=method)
        assert b.ok[0]
        assert np.abs(b.next_states[0] - [4.428571428571429, 1.65]).max() < 1e-7


def test_the_fast_paths_theta_star_is_a_fixed_point_of_the_fast_step_near_the_reference_root(paper_limit_cycles):
    from workers.model.limit_cycle import fast_cycle_theta

    t = paper_limit_cycles
    for xd, y, theta in list(zip(t["fixed_xdot"], t["fixed_y"], t["theta_star"]))[::7]:
        th = fast_cycle_theta(float(xd), float(y))
        b = apex_map([xd, y], [th, 0.0, 0.0])
        # the passive step returns its speed: energy conserved, so its height too
        assert np.abs(b.next_states[0] - [xd, y]).max() < 1e-9
        assert abs(th - theta) < 1e-6
    with pytest.raises(NoLimitCycleError, match="xdot > 0"):
        fast_cycle_theta(-1.0, 1.3)
