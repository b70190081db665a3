"""Planning follows the robot (issue 31): a robot's box, ground, ellipse units, model and actuator limits shape its
plans, and a dynamically similar robot's plan between mapped states is the paper robot's plan mapped (the same
steps with the same seed), re-simulated on its own reference path into its own goal. No robot but the paper's has
a trained policy: these plans choose each step's control with the online law (Eqs. 5-7 solved at the state)."""

import math

import pytest

from service.planning.execution import Executor, Plant
from service.planning.controllers import make_controller
from service.planning.planners import PlannerConfig, build_planner, space_of
from service.planning.sampling import online_control_sampler
from service.planning.scenarios import random_pairs, scenarios_for
from service.planning.space import DEFAULT_BOX
from service.planning.termination import Termination
from service.planning.verify import verify_plan
from workers.model.robot import PAPER, SMALL, similarity
from workers.reference_data import PAPER_SCENARIOS

BIG = PAPER.scaled(2.3, 7.0, "big")
SEEDS = (0, 3)


def _plan(robot, scenario: int, seed: int, planner: str = "rrt-goal"):
    start, goal, _ = scenarios_for(robot)[scenario]
    p = build_planner(None, PlannerConfig(planner=planner), robot=robot, controls=online_control_sampler(robot))
    return start, goal, p.plan(start, goal, seed=seed, termination=Termination(max_nodes=400), include_tree=False)


def test_the_space_is_the_robots():
    si = space_of(None, PlannerConfig(), robot=SMALL, controls=online_control_sampler(SMALL))
    r = math.sqrt(0.5)
    assert si.box.xdot == pytest.approx((0.0, 7.0 * r)) and si.box.y == pytest.approx((0.5, 1.0))
    assert si.validity.min_height == 0.5  # its leg, not the paper's 1 m
    assert (si.lyapunov.s1, si.lyapunov.s2) == pytest.approx((r, 0.15))
    assert si.propagator.dt == pytest.approx(1.25e-3 * r) and si.propagator.params == SMALL.params
    # a margin is in the robot's ellipse units: 0.9 of its own s1 and s2
    inner = si.with_margin(0.9).node_validity
    assert inner.box.xdot == pytest.approx((0.9 * r, 7.0 * r - 0.9 * r))
    assert inner.box.y == pytest.approx((0.5 + 0.9 * 0.15, 1.0 - 0.9 * 0.15))
    assert inner.min_height == pytest.approx(0.5 + 0.9 * 0.15)
    # the paper's own, as before
    paper = space_of(None, PlannerConfig(), controls=online_control_sampler())
    assert paper.box == DEFAULT_BOX and paper.validity.min_height == 1.0 and paper.to_paper == (1.0, 1.0)


def test_scenarios_are_the_papers_mapped():
    assert scenarios_for(PAPER) == PAPER_SCENARIOS
    r = math.sqrt(0.5)
    (s, g, steps), *_ = scenarios_for(SMALL)
    assert s == pytest.approx((2.0 * r, 0.65)) and g == pytest.approx((5.0 * r, 0.65)) and steps == 5
    for start, goal in random_pairs(5, robot=SMALL):
        assert SMALL.params.l0 < start[1] < SMALL.y_range[1] and goal[0] <= SMALL.xdot_range[1]


@pytest.mark.parametrize("robot", [BIG, SMALL], ids=lambda r: r.name)
@pytest.mark.parametrize("scenario", range(len(PAPER_SCENARIOS)))
def test_a_similar_robots_plan_is_the_papers_mapped(robot, scenario):
    units = similarity(PAPER, robot)
    for seed in SEEDS:
        start, goal, mine = _plan(robot, scenario, seed)
        assert mine.found, mine.message
        check = verify_plan(mine, start, goal, robot=robot)  # its own reference path, its own goal region
        assert check.verified, check.reason
        assert robot.lyapunov().at(check.final_state, goal) <= 0.1
        _, _, paper = _plan(PAPER, scenario, seed)
        assert mine.n_steps == paper.n_steps  # the same plan: same steps with the same seed
        for a, b in zip(paper.steps, mine.steps):
            assert b.next_state[0] / units.speed == pytest.approx(a.next_state[0], abs=1e-6)
            assert b.next_state[1] / units.length == pytest.approx(a.next_state[1], abs=1e-6)
            assert b.mcot == pytest.approx(a.mcot, rel=1e-6)


@pytest.mark.parametrize("planner", ["rrt", "rrt-robust"])
def test_every_rrt_plans_the_same_for_a_similar_robot(planner):
    units = similarity(PAPER, BIG)
    _, _, paper = _plan(PAPER, 3, 1, planner)
    start, goal, mine = _plan(BIG, 3, 1, planner)
    assert paper.found and mine.found and mine.n_steps == paper.n_steps
    assert verify_plan(mine, start, goal, robot=BIG).verified
    # the energy of a step is mu lam times the paper's (16.1: a 560 kg hopper on a 2.3 m leg), its MCOT the same
    assert mine.energy_j == pytest.approx(paper.energy_j * units.energy, rel=1e-6)


def test_online_replanning_needs_no_policy():
    # pushes of sigma = 1 leave the plan's funnels: the replans are planned with the online law, in the small
    # robot's box (the reasons name it)
    start, goal, plan = _plan(SMALL, 0, SEEDS[0], "rrt-robust")
    ex = Executor(make_controller("online-replan", None, goal, robot=SMALL), plan, start, goal,
                  plant=Plant("fast", robot=SMALL), push_sigma=1.0, hold=0)
    _, trials = ex.run(4, seed=1)
    assert sum(t.replans for t in trials) > 0
    assert all("y in (0.5, 1]" in t.reason for t in trials if t.reason.startswith("pushed"))


def test_a_plan_for_a_robot_fails_verification_on_another():
    # the check has teeth: the small robot's plan re-simulated on the paper's hopper goes nowhere near its goal
    start, goal, plan = _plan(SMALL, 0, SEEDS[0])
    assert not verify_plan(plan, start, goal, robot=PAPER).verified


def test_executions_push_in_the_robots_ellipse_units():
    # sigma = 0.3 is 0.3 s1 m/s and 0.3 s2 m of that robot: the small robot's trials are the paper's mapped
    results = {}
    for robot in (PAPER, SMALL):
        start, goal, plan = _plan(robot, 0, SEEDS[0])
        ex = Executor(make_controller("online", None, goal, robot=robot), plan, start, goal,
                      plant=Plant("fast", robot=robot), push_sigma=0.3, hold=0)
        results[robot.name] = ex.run(3, seed=5)[1]
    units = similarity(PAPER, SMALL)
    for a, b in zip(results["paper"], results["small"]):
        assert (a.success, a.steps) == (b.success, b.steps)
        for ra, rb in zip(a.records, b.records):
            assert rb.push[0] / units.speed == pytest.approx(ra.push[0], rel=1e-12)
            assert rb.push[1] / units.length == pytest.approx(ra.push[1], rel=1e-12)
            assert rb.v_before == pytest.approx(ra.v_before, rel=1e-6)


def test_the_plant_is_the_robots_with_model_error():
    plant = Plant("fast", 1.2, 0.9, 1.1, robot=SMALL)
    p = plant.params
    assert (p.m, p.k, p.l0) == pytest.approx((10.0 * 1.2, 8000.0 * 0.9, 0.5 * 1.1))
    # the integrator keeps the nominal robot's step whatever the leg factor (the paper's: exactly DEFAULT_DT)
    assert plant.propagator().dt == SMALL.dt
    assert Plant("fast", leg_factor=1.1).propagator().dt == 1.25e-3
