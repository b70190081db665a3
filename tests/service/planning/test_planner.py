"""The planner's pieces in isolation, and end-to-end plans re-simulated with the reference path."""

import math

import numpy as np
import pytest

from service.planning.goal import GOAL_V, GoalRegion, StepOntoGoal
from service.planning.planners import PLANNERS, PlannerConfig, build_planner
from service.planning.placement import new_fixed_point
from service.planning.tree import Tree, nearest_neighbor
from service.planning.space import VerifiedFunnels
from service.planning.status import PlanStatus
from service.planning.termination import Termination
from service.planning.verify import verify_plan
from tests.helpers import quick_policy
from workers.model import OrbitalLyapunov
from workers.reference_data import PAPER_SCENARIOS


def test_nearest_neighbor_is_euclidean():
    states = np.array([[2.0, 1.3], [3.0, 1.9], [2.5, 1.2]])
    assert nearest_neighbor(states, (2.6, 1.25)) == 2
    assert nearest_neighbor(states, (3.1, 1.5)) == 1  # closer in y-weighted terms it would differ; Euclidean here
    assert nearest_neighbor(states[:1], (9.0, 9.0)) == 0


def test_new_fixed_point_puts_x_near_on_its_roa_boundary():
    L = OrbitalLyapunov()
    x_near = (3.0, 1.5)
    for x_rand in [(6.0, 1.5), (3.0, 1.9), (1.0, 1.1), (4.0, 1.0)]:
        fp = new_fixed_point(x_near, x_rand, L.deltas)
        phi = math.atan2(x_rand[1] - x_near[1], x_rand[0] - x_near[0])
        assert fp == pytest.approx((3.0 + math.cos(phi), 1.5 + 0.3 * math.sin(phi)))
        assert L.value(x_near, fp) == pytest.approx(1.0)  # V(x_near; x_fixed) = c


class _Scripted:
    """A policy returning a fixed control, for rejection tests."""

    policy_id = None

    def __init__(self, u):
        self.u = np.asarray(u, float)

    def __call__(self, x_i, x_k):
        return np.atleast_2d(self.u)


def test_failed_or_low_steps_are_rejected():
    # theta = 1.2 rad: the step lands far too low or fails: every node rejected
    planner = build_planner(_Scripted([1.2, 0.0, 0.0]), config=PlannerConfig(planner="rrt"))
    r = planner.plan((2.0, 1.3), (5.0, 1.3), seed=0, termination=Termination(max_nodes=50))
    assert r.status == PlanStatus.NO_PATH.value and r.tree_size == 1 and not r.found
    assert r.iterations == 500  # the iteration budget (10 per node) ended it, not the node budget
    assert r.closest.state == (2.0, 1.3)
    assert planner.si.step((2.0, 1.3), (0.16, 0.0, 0.0)) is not None
    assert planner.si.step((2.0, 0.9), (0.1, 0.0, 0.0)) is None  # apex below touchdown: step fails


def test_path_to_follows_parents():
    t = Tree(2)  # grows past its first capacity
    for s, p in [((0, 0), -1), ((1, 0), 0), ((2, 0), 0), ((3, 0), 2), ((4, 0), 3)]:
        t.add(s, p)
    assert t.size == 5 and t.path_to(4) == [0, 2, 3, 4] and t.path_to(1) == [0, 1]


def test_invalid_start_and_goal_and_time_budget():
    planner = build_planner(_Scripted([0.2, 0.0, 0.0]))
    assert planner.plan((2.0, 0.95), (5.0, 1.3)).status == "invalid_start"
    assert planner.plan((2.0, 1.3), (8.0, 1.3)).status == "invalid_goal"
    r = planner.plan((2.0, 1.3), (6.5, 1.9), termination=Termination(max_nodes=10000, time_budget_ms=0.0))
    assert r.status == "time_budget_exceeded" and not r.found and r.closest is not None
    assert planner.plan((2.0, 1.3), (2.05, 1.3)).n_steps == 0  # already at the goal
    with pytest.raises(ValueError, match="unknown planner"):
        PlannerConfig(planner="prm")


def test_the_goal_threshold_is_one_constant():
    region = GoalRegion((3.0, 1.5))
    assert region.threshold == GOAL_V == 0.1 == PlannerConfig().goal_v
    assert region.reached((3.0 + math.sqrt(0.1) - 1e-9, 1.5)) and not region.reached((3.0 + math.sqrt(0.1) + 1e-9, 1.5))


def test_the_planners_are_compositions_of_one_planner_and_its_parts():
    built = {name: build_planner(_Scripted([0.2, 0.0, 0.0]), PlannerConfig(planner=name)) for name in PLANNERS}
    assert {b.name for b in built.values()} == set(PLANNERS)
    rrt, goal, robust = built["rrt"], built["rrt-goal"], built["rrt-robust"]
    assert rrt.goal_bias == 0 and rrt.goal_connection is None and rrt.funnel_scale == 1  # Algorithm 1 as published
    assert goal.goal_bias == 0.2 and goal.goal_connection == StepOntoGoal(roa_scale=1.0, finish=False)
    assert robust.goal_connection == StepOntoGoal(roa_scale=0.5, finish=True) and robust.funnel_scale == 0.5
    # the same parts: one propagator and control sampler kind; only rrt-robust's nodes keep a margin
    assert rrt.si.node_validity == goal.si.node_validity == rrt.si.validity
    inner = robust.si.node_validity
    assert inner.box.xdot == pytest.approx((0.9, 6.1)) and inner.box.y == pytest.approx((1.27, 1.73))
    assert inner.min_height == pytest.approx(1.27) and robust.si.validity == rrt.si.validity
    # new fixed points: x_near at V = funnel_scale
    assert robust.placement.deltas == pytest.approx((math.sqrt(0.5), 0.3 * math.sqrt(0.5)))


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return quick_policy(tmp_path_factory.mktemp("policy"))


def test_the_tree_never_holds_more_than_max_nodes(policy):
    # rrt-goal can add two nodes in one iteration (the step onto the goal's cycle): the cap still holds
    p = build_planner(policy, config=PlannerConfig(planner="rrt-goal"))
    for n in (1, 2, 3, 7):
        for seed in range(20):
            r = p.plan((2.0, 1.3), (6.5, 1.9), seed=seed, termination=Termination(max_nodes=n))
            assert r.tree_size <= n + 1 and len(r.tree) == r.tree_size


@pytest.mark.parametrize("planner", ["rrt", "rrt-goal"])
def test_paper_scenarios_end_to_end_verified(policy, planner):
    p = build_planner(policy, config=PlannerConfig(planner=planner))
    for start, goal, _ in PAPER_SCENARIOS:
        for seed in (0, 1):
            r = p.plan(start, goal, seed=seed)
            assert r.found, (start, goal, seed, r.closest)
            v = verify_plan(r, start, goal)
            assert v.verified and v.v_goal <= 0.1 and v.max_deviation < 1e-5  # fast vs reference, compounded
            # every step's apex height stays above l0 and every node is in the box
            assert all(s.next_state[1] > 1.0 and 0 <= s.next_state[0] <= 7 for s in r.steps)
            assert r.steps[0].state == tuple(start)
            assert r.largest_step_v == max(s.v_next for s in r.steps)


def test_plans_are_reproducible_from_the_seed(policy):
    p = build_planner(policy, config=PlannerConfig(planner="rrt"))
    a, b = p.plan((2, 1.3), (5, 1.3), seed=4), p.plan((2, 1.3), (5, 1.3), seed=4)
    assert a.steps == b.steps and a.tree_size == b.tree_size


class TickingClock:
    """time.perf_counter for service.planning.termination: each reading advances it by one tick, so a
    time budget is a count of readings (one per iteration), the same on any machine."""

    TICK_S = 1e-4

    def __init__(self):
        self.t = 0.0

    def perf_counter(self) -> float:
        self.t += self.TICK_S
        return self.t


def test_every_plan_ends_within_its_budget(policy, monkeypatch):
    # 300 seeded random start/goal pairs in the box (1,000 before CI's slower machine), a node budget too large to
    # end them: the time
    # budget must. (Before, a node outside the box could leave NEW_FIXED_POINT resampling for ever.)
    # The clock ticks once per reading, so the budget is 200 iterations here on any machine; how
    # close to a real budget plans end is a speed, measured in bench/plan.py.
    from service.planning import termination

    budget = 20.0  # ms: 200 ticks
    p = build_planner(policy)
    monkeypatch.setattr(termination, "time", TickingClock())
    rng = np.random.default_rng(2026)
    statuses, ended_by_clock = {}, set()
    for k in range(300):
        start = (rng.uniform(0, 7), rng.uniform(1.0, 2.0))
        goal = (rng.uniform(0, 7), rng.uniform(1.0, 2.0))
        r = p.plan(start, goal, seed=k, include_tree=False,
                   termination=Termination(max_nodes=10_000, time_budget_ms=budget))
        statuses[r.status] = statuses.get(r.status, 0) + 1
        # it ended by its status's own rule: the clock (after its 200 iterations), or a path, or invalid input
        if r.status == "time_budget_exceeded":
            # (the closest node may lie in the goal region: a landing on another funnel's step is not a plan)
            assert not r.found and r.closest is not None
            ended_by_clock.add(r.iterations)
        elif r.found:
            assert r.n_steps == 0 or r.steps[-1].v_goal <= GOAL_V and r.iterations <= 200
        else:
            assert r.status.startswith("invalid"), r.status
    # the budget, exactly: 200 ticks after the start (199 where the float sum of ticks rounds past the deadline)
    assert ended_by_clock and ended_by_clock <= {199, 200}, ended_by_clock
    assert statuses.get("time_budget_exceeded", 0) >= 1  # the budget was really what ended some of them
    assert statuses["found"] >= 150, statuses  # and most were planned


def test_verify_plan_rejects_a_plan_that_does_not_hold(policy):
    start, goal = (2.0, 1.3), (5.0, 1.3)
    r = build_planner(policy).plan(start, goal, seed=0)
    assert verify_plan(r, start, goal).verified
    # a planned state moved by 1e-3: the reference path does not drift there
    s0 = r.steps[0]
    moved = r.model_copy(update={"steps": [s0.model_copy(update={"next_state": (s0.next_state[0] + 1e-3,
                                                                                s0.next_state[1])})] + r.steps[1:]})
    v = verify_plan(moved, start, goal)
    assert not v.verified and v.reason.startswith("drifted 1.0e-03")
    # a control the leg cannot land with: the step fails, and the reason says where
    broken = r.model_copy(update={"steps": [s0.model_copy(update={"control": (1.5, 0.0, 0.0)})] + r.steps[1:]})
    v = verify_plan(broken, start, goal)
    assert not v.verified and v.reason.startswith("step from [2.0, 1.3] failed")
    # the plan's steps without the last: it ends short of the goal region
    short = r.model_copy(update={"steps": r.steps[:-1]})
    v = verify_plan(short, start, goal)
    assert not v.verified and v.reason.startswith("final V to the goal") and v.v_goal > GOAL_V


def test_verified_funnels_place_each_fixed_point_on_its_own_level(policy):
    # c* = 0.4 on the left half of the box, 0.2 on the right: every step starts on the boundary of
    # funnel_scale x the level its fixed point has (or inside it, where the level shrank on landing)
    L = OrbitalLyapunov()
    points = tuple((a, b) for a in np.linspace(0, 7, 15) for b in np.linspace(1.0, 2.0, 7))
    levels = tuple(0.4 if a < 3.5 else 0.2 for a, _ in points)
    funnels = VerifiedFunnels(points=points, levels=levels)
    assert funnels.level((1.0, 1.5)) == 0.4 and funnels.level((3.4, 1.5)) == 0.2  # the smallest neighbour
    assert VerifiedFunnels(points=((3.0, 1.5),), levels=(0.9,)).level((5.0, 1.5)) == 0.0  # none within reach
    for planner in ("rrt-goal", "rrt-robust"):
        p = build_planner(policy, config=PlannerConfig(planner=planner, funnels=funnels))
        scale = p.funnel_scale
        for seed in range(3):
            r = p.plan((2.0, 1.3), (5.0, 1.3), seed=seed)
            assert r.found and r.funnels == "verified"
            for i, s in enumerate(r.steps):
                assert s.funnel_level == funnels.level(s.fixed_point)
                placed = L.at(s.state, s.fixed_point) <= scale * s.funnel_level + 1e-9
                # the last step may be the finishing one (onto the goal, or a fixed point in the goal region moved
                # against the policy's miss): not placed on a boundary, it starts inside the goal's own funnel
                finishing = (i == len(r.steps) - 1 and L.at(s.fixed_point, (5.0, 1.3)) <= GOAL_V
                             and L.at(s.state, (5.0, 1.3)) <= funnels.level((5.0, 1.3)) + 1e-9)
                assert placed or finishing, (i, s)
    # the assumed funnels: the same plans as before, and they say so
    plain = build_planner(policy, config=PlannerConfig(planner="rrt-goal")).plan((2.0, 1.3), (5.0, 1.3), seed=0)
    assert plain.funnels == "assumed" and all(s.funnel_level == 1.0 for s in plain.steps)
    # nowhere verified: no fixed point can be placed
    none = build_planner(policy, config=PlannerConfig(planner="rrt-goal", funnels=VerifiedFunnels(
        points=((3.0, 1.5),), levels=(0.0,))))
    assert not none.plan((2.0, 1.3), (5.0, 1.3), seed=0, termination=Termination(max_nodes=50)).found


def test_a_clearance_keeps_every_intermediate_state_away_from_the_ground_and_the_edges(policy):
    L = OrbitalLyapunov()
    p = build_planner(policy, config=PlannerConfig(planner="rrt-robust", clearance=1.5))
    found = 0
    for seed in range(4):
        r = p.plan((2.0, 1.3), (5.0, 1.3), seed=seed)
        found += r.found
        for s in r.steps[:-1]:
            x = s.next_state
            if L.at(x, (5.0, 1.3)) > GOAL_V:  # short of the goal region: inside the margin
                assert x[1] > 1.0 + 1.5 * L.s2 and 1.5 * L.s1 <= x[0] <= 7 - 1.5 * L.s1
        if r.found:
            assert L.at(r.steps[-1].next_state, (5.0, 1.3)) <= GOAL_V  # the last may sit inside the margin
    assert found >= 3
    # the option replaces rrt-robust's own 0.9, and 0 takes it away
    assert build_planner(policy, config=PlannerConfig(planner="rrt-robust", clearance=0)).si.node_validity.min_height == 1.0
