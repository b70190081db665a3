"""An optimisation job's spec for a robot (workers/jobspec.build_optimise_spec(robot=)): the paper's is what it was
before robots existed, digit for digit; another robot's takes its model, ROA axes and actuator limits, and the
paper's fixed points mapped onto it."""

import json
import math

import pytest

from workers.jobspec import build_optimise_spec, default_fixed_points
from workers.model import OrbitalLyapunov
from workers.model.robot import PAPER, SMALL, Robot
from workers.reference_data import PAPER_FIXED_POINTS
from workers.sampler import requested_sampler
from workers.trajopt import Bounds, OptimiseSettings

GRID = requested_sampler(grid=(5, 21), levels=None, random=None, seed=0)


def before_robots(alpha, max_force, theta, gradients):
    """The settings as build_optimise_spec wrote them before robots (the paper's constants, hard-wired)."""
    return OptimiseSettings(lyapunov=OrbitalLyapunov(alpha=alpha), gradients=gradients,
                            bounds=Bounds(theta=theta, p_c=(0.0, max_force), p_r=(0.0, max_force))).as_dict()


def test_the_papers_spec_is_the_one_stored_before_robots():
    spec = build_optimise_spec(sampler=GRID, paper=True)
    assert json.dumps(spec.settings) == json.dumps(before_robots(0.9, 10000.0, (-0.5, 1.0), "exact"))
    assert spec.fixed_points == list(PAPER_FIXED_POINTS)
    asked = build_optimise_spec(sampler=GRID, fixed_points=[(3, 1.5)], alpha=0.5, max_force=5000, theta_bounds=(0, 1),
                                gradients="fd", robot=PAPER)
    assert json.dumps(asked.settings) == json.dumps(before_robots(0.5, 5000, (0, 1), "fd"))


def test_another_robots_spec_is_its_own():
    spec = build_optimise_spec(sampler=GRID, paper=True, robot=SMALL)
    s = spec.settings
    assert s["params"] == {"m": 10.0, "g": 10.0, "l0": 0.5, "k": 8000.0, "eps": SMALL.params.eps,
                           "t_max": SMALL.params.t_max}
    assert s["bounds"]["p_c"] == (0.0, 1250.0) and s["bounds"]["theta"] == (-0.5, 1.0)
    assert math.isclose(s["lyapunov"]["s1"], math.sqrt(0.5)) and math.isclose(s["lyapunov"]["s2"], 0.15)
    # the paper's (2, 1.3) at the same Froude number and relative height: (2 sqrt(0.5), 0.65)
    assert spec.fixed_points[0] == (2 * math.sqrt(0.5), 0.65) and len(spec.fixed_points) == 7
    assert default_fixed_points(PAPER) == list(PAPER_FIXED_POINTS)
    stiff = Robot(name="stiff", params=PAPER.params.__class__(k=64000.0), p_c_max=2000.0, p_r_max=3000.0)
    s = build_optimise_spec(sampler=GRID, fixed_points=[(3, 1.5)], robot=stiff).settings
    assert s["params"]["k"] == 64000.0 and s["bounds"]["p_c"] == (0.0, 2000.0) and s["bounds"]["p_r"] == (0.0, 3000.0)


@pytest.mark.parametrize("kw,message", [(dict(max_force=1250.5), "exceeds the actuator limit of robot 'small', 1250 N"),
                                        (dict(theta_bounds=(-0.6, 0.5)), "outside the foot-angle limits of robot 'small'"),
                                        (dict(theta_bounds=(0.0, 1.1)), "outside the foot-angle limits of robot 'small'")])
def test_a_job_may_narrow_the_robots_limits_but_not_widen_them(kw, message):
    with pytest.raises(ValueError, match=message):
        build_optimise_spec(sampler=GRID, paper=True, robot=SMALL, **kw)
    narrowed = build_optimise_spec(sampler=GRID, paper=True, robot=SMALL, max_force=1000.0, theta_bounds=(0.0, 0.9))
    assert narrowed.settings["bounds"]["p_c"] == (0.0, 1000.0)


def test_the_papers_points_on_a_robot_with_a_narrower_box_stay_inside_it():
    from workers.model import HopperParams
    from workers.model.robot import Robot

    hop = Robot(name="hop30", params=HopperParams(m=30.0, l0=0.8, k=20000.0), p_c_max=3000.0, p_r_max=3000.0,
                s1=0.9, s2=0.24, xdot_range=(0.0, 5.0), y_range=(0.8, 1.6))
    for x, y in build_optimise_spec(sampler=GRID, paper=True, robot=hop).fixed_points:
        assert 0.0 <= x <= 5.0 and 0.8 < y <= 1.6
