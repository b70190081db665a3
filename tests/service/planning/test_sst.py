"""SST over the funnels (service/planning/sst.py): known optima, anytime costs, the energy of a plan,
reproducibility, pruning. Truth: the goal region itself, the reference path's re-simulation."""

import math

import pytest

from service.planning.goal import GOAL_V
from service.planning.planners import PlannerConfig, SSTOptions, build_planner
from service.planning.termination import Termination
from service.planning.verify import verify_plan
from tests.helpers import quick_policy
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov

L = OrbitalLyapunov()
SHORT = Termination(max_iterations=400)


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return quick_policy(tmp_path_factory.mktemp("policy"))


def sst(policy, **options):
    return build_planner(policy, config=PlannerConfig(planner="sst", options=SSTOptions(**options)))


def test_a_start_in_the_goal_region_is_the_empty_plan(policy):
    r = sst(policy).plan((3.0, 1.5), (3.05, 1.52), seed=0, termination=SHORT)
    assert r.found and r.n_steps == 0 and r.energy_j == 0.0 and r.cost_history[0].cost == 0.0


def test_one_step_apart_the_plan_is_the_step_onto_the_goal(policy):
    # inside the goal's funnel (V = 0.5): one step onto the goal's cycle is the fewest there can be
    start, goal = (3.0, 1.5), (3.0 + math.sqrt(0.5) * L.s1, 1.5)
    r = sst(policy, objective="steps").plan(start, goal, seed=0, termination=SHORT)
    assert r.found and r.n_steps == 1 and r.steps[0].fixed_point == goal
    assert L.at(r.steps[0].next_state, goal) <= GOAL_V and r.first_cost == 1.0


@pytest.mark.parametrize("objective", ["energy", "steps"])
def test_the_returned_plan_never_costs_more_than_the_first(policy, objective):
    r = sst(policy, objective=objective).plan((2.0, 1.3), (5.0, 1.3), seed=3, termination=Termination(
        max_iterations=3000))
    assert r.found and r.objective == objective and r.cost_history
    costs = [h.cost for h in r.cost_history]
    assert costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)  # each entry an improvement
    assert costs[-1] <= r.first_cost == costs[0]
    assert [h.elapsed_ms for h in r.cost_history] == sorted(h.elapsed_ms for h in r.cost_history)
    returned = r.energy_j if objective == "energy" else r.n_steps
    assert returned == pytest.approx(costs[-1], rel=1e-12)


def test_a_plans_energy_is_the_sum_of_its_steps_and_holds_on_the_reference_path(policy):
    p = DEFAULT_PARAMS
    for planner in ("sst", "rrt-goal"):
        r = build_planner(policy, config=PlannerConfig(planner=planner)).plan((2.0, 1.3), (4.0, 1.6), seed=1,
                                                                                termination=Termination(
                                                                                    max_iterations=2000))
        assert r.found and r.energy_j == pytest.approx(sum(s.energy_j for s in r.steps), rel=1e-12)
        assert r.distance_m == pytest.approx(sum(s.distance_m for s in r.steps), rel=1e-12)
        for s in r.steps:
            assert s.energy_j == pytest.approx(s.mcot * p.m * p.g * s.distance_m, rel=1e-12) and s.energy_j > 0
        v = verify_plan(r, (2.0, 1.3), (4.0, 1.6))
        assert v.verified and v.energy_j == pytest.approx(r.energy_j, rel=1e-3)


def test_the_same_seed_gives_the_same_plan_and_pruning_keeps_a_sparse_tree(policy):
    a = sst(policy).plan((5.0, 1.3), (2.0, 1.6), seed=5, termination=Termination(max_iterations=1500))
    b = sst(policy).plan((5.0, 1.3), (2.0, 1.6), seed=5, termination=Termination(max_iterations=1500))
    assert a.found and [s.control for s in a.steps] == [s.control for s in b.steps]
    assert [h.cost for h in a.cost_history] == [h.cost for h in b.cost_history]
    # nodes that lost to a cheaper one in their witness's radius are pruned: the tree is a fraction of the iterations
    assert a.tree_size == len(a.tree) < a.iterations / 2
    assert all(-1 <= n.parent < i for i, n in enumerate(a.tree)) and a.tree[0].parent == -1


def test_the_margin_makes_plans_meant_for_execution(policy):
    r = sst(policy, margin=True).plan((2.0, 1.3), (5.0, 1.3), seed=0, termination=Termination(max_iterations=2000))
    assert r.found and L.at(r.steps[-1].next_state, (5.0, 1.3)) <= GOAL_V
    assert all(L.at(s.state, s.fixed_point) <= 0.5 + 1e-9 for s in r.steps[:-1])  # nodes inside half the region
    with pytest.raises(ValueError, match="SSTOptions are not the options of the rrt-goal planner"):
        PlannerConfig(planner="rrt-goal", options=SSTOptions(objective="steps"))
    with pytest.raises(ValueError, match="Input should be 'energy' or 'steps'"):
        sst(policy, objective="time")


def test_best_near_picks_the_cheapest_active_node_within_the_radius_else_the_nearest(policy):
    from service.planning.tree import PrunedTree

    planner = sst(policy)
    x, r = (3.0, 1.5), planner.selection_radius
    tree = PrunedTree()
    # (offset in units of the radius along xdot (s1 = 1), cost, active); x itself is no node
    for dx, cost, active in ((1.5, 0.0, True), (0.2, 5.0, True), (0.5, 2.0, True), (0.9, 9.0, True),
                             (0.1, 1.0, False)):
        i = tree.add((x[0] + dx * r * L.s1, x[1]), parent=-1 if tree.size == 0 else 0)
        tree.cost[i], tree.active[i] = cost, active
    picked = planner.best_near(tree, x, bound=math.inf)
    assert picked == 2, f"BEST_NEAR picked node {picked} (cost {tree.cost[picked]}), not the cheapest within the radius"
    # a bound of 2: no node within the radius can beat it (cost + its least step >= 2); the nearest that can
    assert planner.best_near(tree, x, bound=2.0 + planner.objective.lower_bound()) == 0
    far = (x[0] - 3 * r * L.s1, x[1])  # none within the radius: the nearest active node (the inactive one is nearer)
    assert planner.best_near(tree, far, bound=math.inf) == 1
    tree.active[:] = False
    assert planner.best_near(tree, x, bound=math.inf) is None
