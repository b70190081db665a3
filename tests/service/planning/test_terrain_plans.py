"""Plans on a terrain (issue 32): the same planners over (xdot, y_rel, X) nodes and the terrain's step. On `flat`
without a goal position they are the flat plans, step for step; on stairs, stepping stones and rough ground every
found plan's steps, re-simulated one by one on the reference path's TerrainPropagator, land where the plan says.
Each step's control is the online law's (Eqs. 5-7 solved at the state: no trained policy needed)."""

import math

import pytest

from service.planning.planners import PlannerConfig, build_planner
from service.planning.sampling import online_control_sampler
from service.planning.terrain_planner import build_terrain_planner
from service.planning.terrain_verify import verify_terrain_plan
from service.planning.termination import Termination
from workers.model import make_propagator
from workers.model import terrain_courses as tc
from workers.model.robot import PAPER
from workers.model.terrain import Terrain, flat
from workers.model.terrain_step import TerrainPropagator

CONTROLS = online_control_sampler()
START, GOAL, GOAL_X = (0.0, 2.0, 1.3), (3.0, 1.3), 6.0
COURSES = {"stairs 0.1": tc.stairs(step_height=0.1, direction="updown", seed=0),
           "stones 0.2": tc.stepping_stones(gap=0.2, seed=0),
           "rough 0.05": tc.rough(sigma=0.05, seed=0)}
REFERENCE = make_propagator("reference", PAPER.params)


def _term(planner):
    # sst runs its whole budget: a small tree keeps it short
    return Termination(max_nodes=60, time_budget_ms=600) if planner == "sst" else Termination(max_nodes=300)


@pytest.mark.parametrize("planner", ["rrt", "rrt-goal", "rrt-robust", "sst"])
def test_flat_terrain_without_goal_x_is_the_flat_plan(planner):
    # no clock: the same iterations (sst solves more per iteration: fewer of them)
    term = lambda: Termination(max_nodes=200, max_iterations=60 if planner == "sst" else 150)  # noqa: E731
    cfg = PlannerConfig(planner=planner)
    a = build_planner(None, cfg, controls=CONTROLS).plan((2.0, 1.3), (5.0, 1.3), seed=1, termination=term())
    b = build_terrain_planner(None, cfg, flat(), controls=CONTROLS).plan((0.0, 2.0, 1.3), (5.0, 1.3), seed=1,
                                                                          termination=term())
    assert a.found and b.found and (a.n_steps, a.tree_size, a.iterations) == (b.n_steps, b.tree_size, b.iterations)
    X = 0.0
    for s, t in zip(a.steps, b.steps):
        assert t.control == s.control and t.fixed_point == s.fixed_point and t.next_relative == s.next_state
        assert t.state == (X, s.state[0], s.state[1]) and t.foothold[1] == 0.0
        X += s.distance_m
        assert t.next_state[0] == pytest.approx(X, abs=1e-12) and t.next_state[1:] == s.next_state
        assert (t.v_next, t.v_goal, t.energy_j) == (s.v_next, s.v_goal, s.energy_j)
    assert b.energy_j == a.energy_j and b.terrain == "flat" and b.goal_x is None


def _resimulated_one_by_one(terrain: Terrain, steps):
    """Each step from the plan's own apex on the reference path: foothold and next apex within 1e-6."""
    ref = TerrainPropagator(REFERENCE, terrain)
    for s in steps:
        out = ref.propagate(s.state, s.control)
        assert out.ok, (s.state, out.kind)
        fx, fh = out.foothold
        assert terrain.is_ground(fx) and terrain.height_at(fx) == fh  # on the ground's top
        assert max(abs(a - b) for a, b in zip(out.foothold, s.foothold)) < 1e-6
        assert max(abs(a - b) for a, b in zip(out.next_state, s.next_state)) < 1e-6


@pytest.mark.parametrize("course", list(COURSES))
@pytest.mark.parametrize("planner", ["rrt-goal", "rrt-robust", "sst"])
def test_plans_on_courses_land_where_they_say(course, planner):
    terrain = COURSES[course]
    p = build_terrain_planner(None, PlannerConfig(planner=planner), terrain, goal_x=GOAL_X, controls=CONTROLS)
    found = 0
    for seed in (0, 1):
        r = p.plan(START, GOAL, seed=seed, termination=_term(planner))
        if not r.found:
            continue
        found += 1
        assert r.steps[0].state == START and r.goal_x == GOAL_X
        last = r.steps[-1]
        assert last.next_state[0] >= GOAL_X and p.si.lyapunov.at(last.next_relative, GOAL) <= 0.1
        for s, t in zip(r.steps, r.steps[1:]):
            assert t.state == s.next_state  # one chain of apexes
        for s in r.steps:
            # the node's relative state is the next apex relative to the foothold it took off from; valid there
            assert s.next_relative[1] == pytest.approx(s.next_state[2] - s.foothold[1], abs=1e-12)
            assert s.relative_state == (s.state[1], s.state[2] - s.foothold[1])
            assert p.si.validity(s.next_relative) and s.v_next == p.si.lyapunov.at(s.next_relative, s.fixed_point)
            if planner != "sst":  # the robust margin binds every intermediate node
                assert p.si.node_validity(s.next_relative) or s is last
        _resimulated_one_by_one(terrain, r.steps)
        v = verify_terrain_plan(r, START, GOAL, terrain, goal_x=GOAL_X)
        assert v.verified, v.reason
        if course != "rough 0.05":  # the plan crosses the course's features: footholds on more than one segment
            assert len({terrain.segment_index(s.foothold[0]) for s in r.steps}) >= 2
    assert found >= 1


def test_the_goal_is_beyond_goal_x():
    # a start already at the goal gait: the plan hops along the goal's cycle until X >= goal_x, each step aimed at it
    p = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), COURSES["stairs 0.1"], goal_x=8.0,
                              controls=CONTROLS)
    r = p.plan((0.0, 3.0, 1.3), GOAL, seed=0, termination=Termination(max_nodes=100))
    assert r.found and r.steps[-1].next_state[0] >= 8.0 and all(s.next_state[0] < 8.0 for s in r.steps[:-1])
    assert r.n_steps >= 3 and r.steps[-1].fixed_point == GOAL
    # without goal_x the start is already there: no step
    q = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), COURSES["stairs 0.1"], controls=CONTROLS)
    assert q.plan((0.0, 3.0, 1.3), GOAL, seed=0).n_steps == 0


def test_the_closest_node_of_a_failed_plan_is_the_one_farthest_along_x():
    """A goal position the tree never reaches (beyond the course, as the use case would refuse): the closest node is
    the tree's farthest X, not the start (already at the goal gait, V = 0)."""
    course = COURSES["stairs 0.1"]
    p = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), course, goal_x=course.x_range[1] + 50.0,
                              controls=CONTROLS)
    r = p.plan((0.0, 3.0, 1.3), GOAL, seed=0, termination=Termination(max_nodes=80))
    assert not r.found and r.tree_size > 10
    farthest = max(n.state[0] for n in r.tree)
    c = r.closest
    assert c.state[0] == farthest > 1.0 and c.n_steps >= 1
    assert c.short_of_goal_x == pytest.approx(course.x_range[1] + 50.0 - farthest)


def test_a_start_off_the_ground_is_invalid():
    stones = COURSES["stones 0.2"]
    gap = next(g for g in stones.gaps() if g[0] > 2.0)
    p = build_terrain_planner(None, PlannerConfig(), stones, goal_x=GOAL_X, controls=CONTROLS)
    over_gap = p.plan(((gap[0] + gap[1]) / 2, 2.0, 1.3), GOAL)
    assert over_gap.status == "invalid_start" and not over_gap.found and over_gap.n_steps == 0
    # relative to the ground under it: 1.3 m above a stone at 0 is valid, 0.9 m is below the leg
    assert p.plan((0.0, 2.0, 0.9), GOAL).status == "invalid_start"
    steps = tc.stairs(step_height=0.5, direction="up", seed=0)
    X = next(s[0] for s in steps.segments if s[2] == 0.5) + 0.1  # on the first stair, 0.5 m up
    assert build_terrain_planner(None, PlannerConfig(), steps, controls=CONTROLS).plan(
        (X, 2.0, 1.3), GOAL).status == "invalid_start"  # 0.8 m above its ground
    with pytest.raises(ValueError, match="X, xdot, Y"):
        p.plan((2.0, 1.3), GOAL)


def test_the_foothold_aware_control_sees_the_ground_it_lands_on():
    # one step up by 0.2 m just ahead: the control chosen for the relative height over the stair it lands on
    terrain = Terrain.from_segments([[-5.0, 0.3, 0.0], [0.3, 20.0, 0.2]])
    p = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), terrain, goal_x=3.0, controls=CONTROLS)
    r = p.plan((0.0, 3.0, 1.4), GOAL, seed=0, termination=Termination(max_nodes=100))
    assert r.found
    first = r.steps[0]
    assert first.foothold[1] == 0.2 and first.relative_state[1] == pytest.approx(1.2)
    assert first.control == CONTROLS.select(first.fixed_point, (3.0, 1.4 - 0.2))
    assert not math.isclose(first.control[0], CONTROLS.select(first.fixed_point, (3.0, 1.4))[0])
