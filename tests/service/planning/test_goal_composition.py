"""Plans composed of funnels all the way to the goal (issue 27): a plan's last step enters a funnel inside the
goal region, never only a landing there on another fixed point's step; the controllers that land on the fixed
point itself (online) then end in the goal region too, and adapting the model never costs success.

The truth of the first tests is a plant whose policy misses every fixed point it aims at by a known offset (as
the learned policy does where it extrapolates): where a plan lands is then known exactly. The rest run the
learned policy on the reference plant, on the issue's scenarios and on seeded random pairs across the box."""

from __future__ import annotations

import numpy as np
import pytest

from service.planning.controllers import CONTROLLERS, make_controller
from service.planning.execution import Executor, Plant
from service.planning.goal import FINISH_V, GOAL_V, GoalRegion, StepOntoGoal
from service.planning.planners import PLANNERS, PlannerConfig, build_planner
from service.planning.rrt import RRT
from service.planning.scenarios import random_pairs
from service.planning.space import (AssumedFunnels, PlanningBox, SpaceInformation, StateValidity, TrainingHull,
                                    VerifiedFunnels)
from service.planning.termination import Termination
from tests.helpers import quick_policy
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov, StatePropagator, StepOutcome
from workers.reference_data import PAPER_FIXED_POINTS

L = OrbitalLyapunov()


class MissingPlant(StatePropagator):
    """Every step lands `bias` off the fixed point its control aims at (the control carries the fixed point)."""

    method = "missing"

    def __init__(self, bias):
        super().__init__(DEFAULT_PARAMS)
        self.bias = bias

    def propagate(self, x, u):
        return StepOutcome.done((u[0] + self.bias[0], u[1] + self.bias[1]), 0.1, 1.0, self.params)

    def batch(self, states, controls, *, parallel=None):
        raise NotImplementedError


class AimAt:
    """A control sampler whose control names the fixed point it aims at (the plant above reads it)."""

    def select(self, x_fixed, x_near):
        return (float(x_fixed[0]), float(x_fixed[1]), 0.0)


def _planner(bias, connection=StepOntoGoal(), **kw) -> RRT:
    valid = StateValidity(PlanningBox(), DEFAULT_PARAMS.l0)
    si = SpaceInformation(lyapunov=L, validity=valid, node_validity=valid, propagator=MissingPlant(bias),
                          controls=AimAt(), funnels=AssumedFunnels())
    return RRT(si, goal_bias=0.2, goal_connection=connection, **kw)


START, GOAL = (2.0, 1.5), (5.0, 1.5)


@pytest.mark.parametrize("connection", [None, StepOntoGoal(), StepOntoGoal(roa_scale=0.5, finish=True)])
def test_a_plan_ends_in_a_funnel_inside_the_goal_region_where_the_policy_misses_its_fixed_points(connection):
    # V(landing; fixed point) = 0.16: a step aimed 0.4 m/s short of the goal lands in its region (V 0 there)
    bias = (0.4, 0.0)
    for seed in range(5):
        r = _planner(bias, connection).plan(START, GOAL, seed=seed, include_tree=False)
        assert r.found
        last = r.steps[-1]
        assert L.at(last.fixed_point, GOAL) <= GOAL_V
        # the landing is the fixed point plus the bias, exactly: the region reached from a funnel inside it
        assert last.next_state == pytest.approx((last.fixed_point[0] + 0.4, last.fixed_point[1]), abs=1e-12)
        assert L.at(last.next_state, GOAL) <= GOAL_V


def test_a_plan_that_could_only_end_on_a_landing_is_not_found():
    # a miss of V = 1: landings reach the goal region only from fixed points at V = 1 of the goal, and no fixed
    # point inside the region is missed by less than the region: no funnel composition reaches it
    r = _planner((1.0, 0.0)).plan(START, GOAL, seed=0, termination=Termination(max_nodes=300))
    assert not r.found and r.status == "no_path" and r.steps == []
    landed = [n for n in r.tree if n.fixed_point is not None and L.at(n.state, GOAL) <= GOAL_V]
    assert landed and all(L.at(n.fixed_point, GOAL) > GOAL_V for n in landed)  # landings only, none composed


def test_the_finishing_step_aims_at_the_goal_first_and_moves_against_a_miss_only_when_it_misses():
    robust = StepOntoGoal(roa_scale=0.5, finish=True)
    # a miss of V 0.04 lands inside the region from the goal's own step: the plan ends on the goal's cycle
    near = _planner((0.2, 0.0), robust, funnel_scale=0.5).plan(START, GOAL, seed=3)
    assert near.found and near.steps[-1].fixed_point == GOAL
    # a miss of V 0.16 does not: the fixed point moved back along the miss to V = FINISH_V of the goal
    far = _planner((0.4, 0.0), robust, funnel_scale=0.5).plan(START, GOAL, seed=3)
    fp = far.steps[-1].fixed_point
    assert far.found and fp[0] < GOAL[0] and fp[1] == pytest.approx(GOAL[1], abs=1e-12)
    assert L.at(fp, GOAL) == pytest.approx(FINISH_V, rel=1e-9)


# --------------------------------------------------------------------------- the learned policy, reference plant
#: The issue's scenarios off the paper's table (start, goal, plan seed), with the store `make demo` builds.
ISSUE_SCENARIOS = [((3.0, 1.6), (5.5, 1.25), 300), ((5.8, 1.7), (2.2, 1.25), 300)]
#: Seeded random start/goal pairs across the box (the benches' draw, another seed).
PAIRS = random_pairs(8, seed=27)
ROBUST = PlannerConfig(planner="rrt-robust")


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return quick_policy(tmp_path_factory.mktemp("policy"))


def _verified():
    """Funnels verified at the paper's table (level 1 at each of its fixed points): the planner composes them
    only within one ellipse unit of those points."""
    return VerifiedFunnels(points=tuple(PAPER_FIXED_POINTS), levels=(1.0,) * len(PAPER_FIXED_POINTS))


def test_a_policy_knows_the_fixed_points_it_was_trained_on(policy):
    hull = TrainingHull.of(policy)
    assert set(hull.points) == set(PAPER_FIXED_POINTS)
    assert hull.contains((3.5, 1.45)) and hull.contains((2.0, 1.3)) and hull.contains((5.0, 1.6))
    assert not hull.contains((5.5, 1.25)) and not hull.contains((2.2, 1.25)) and not hull.contains((1.9, 1.45))
    assert TrainingHull.of(object()) is None  # a policy that does not say


@pytest.mark.parametrize("funnels", ["assumed", "verified"])
def test_a_plan_counts_its_steps_on_extrapolated_funnels(policy, funnels):
    config = PlannerConfig(planner="rrt-robust", funnels=_verified() if funnels == "verified" else None)
    planner = build_planner(policy, config)
    hull = TrainingHull.of(policy)
    start, goal, seed = ISSUE_SCENARIOS[0]
    r = planner.plan(start, goal, seed=seed, include_tree=False)
    assert r.found
    outside = [s for s in r.steps if not hull.contains(s.fixed_point)]
    assert outside  # the goal (5.5, 1.25) lies beyond the paper's fixed points
    if funnels == "assumed":
        assert r.extrapolated_steps == len(outside)
        flagged = [not hull.contains(s.fixed_point) for s in r.steps]
    else:  # beyond the hull but within a unit of a verified funnel: verified, not extrapolated
        assert r.extrapolated_steps == sum(_verified().level(s.fixed_point) == 0.0 for s in outside)
        flagged = [not hull.contains(s.fixed_point) and _verified().level(s.fixed_point) == 0.0 for s in r.steps]
    assert [s.extrapolated for s in r.steps] == flagged  # each step says whether it is one of them


@pytest.mark.parametrize("start,goal,seed", ISSUE_SCENARIOS)
def test_the_issues_scenarios_end_in_the_goal_region_and_every_controller_reaches_it_without_pushes(policy, start,
                                                                                                     goal, seed):
    plan = build_planner(policy, ROBUST).plan(start, goal, seed=seed, include_tree=False)
    assert plan.found and GoalRegion(goal).reached(plan.steps[-1].fixed_point)
    for name in CONTROLLERS:
        ex = Executor(make_controller(name, policy, goal, planner_config=ROBUST), plan, start, goal,
                      plant=Plant("reference"), push_sigma=0.0, hold=0)
        summary, trials = ex.run(2, seed=0)
        assert summary.success_rate == 1.0, (name, [t.v_goal for t in trials])


@pytest.mark.parametrize("funnels", ["assumed", "verified"])
@pytest.mark.parametrize("planner", list(PLANNERS))
def test_every_planner_ends_in_a_funnel_inside_the_goal_region_on_random_pairs(policy, planner, funnels):
    from service.planning.verify import verify_plan

    config = PlannerConfig(planner=planner, funnels=_verified() if funnels == "verified" else None)
    p = build_planner(policy, config)
    found = 0
    for i, (start, goal) in enumerate(PAIRS):
        r = p.plan(start, goal, seed=i, termination=Termination(max_nodes=400), include_tree=False)
        if not r.found:
            continue
        found += 1
        region = GoalRegion(goal)
        assert region.reached(r.steps[-1].fixed_point), (start, goal, r.steps[-1].fixed_point)
        assert verify_plan(r, start, goal).verified  # the reference path ends in the goal region too
    assert found >= (1 if funnels == "verified" else len(PAIRS) // 2), found


def test_random_pairs_executed_with_every_controller_without_pushes_reach_the_goal(policy):
    p = build_planner(policy, ROBUST)
    for i, (start, goal) in enumerate(PAIRS[:4]):
        plan = p.plan(start, goal, seed=i, include_tree=False)
        assert plan.found, (start, goal)
        for name in CONTROLLERS:
            ex = Executor(make_controller(name, policy, goal, planner_config=ROBUST), plan, start, goal,
                          plant=Plant("reference"), push_sigma=0.0, hold=0)
            assert ex.run(1, seed=0)[0].success_rate == 1.0, (start, goal, name)


# --------------------------------------------------------------------------- adapting never costs success
def test_a_control_hedged_over_two_supported_models_lands_in_the_goal_region_under_either():
    from workers.model import HopperParams, make_propagator
    from workers.model.estimation import model_weights
    from workers.online import OnlineSolver

    p = DEFAULT_PARAMS
    heavy = HopperParams(m=p.m * 1.2, g=p.g, l0=p.l0, k=p.k)
    goal, x = (5.5, 1.25), (4.792, 1.23)  # inside the goal's funnel: the plan's last step
    truth = [make_propagator("reference", q) for q in (p, heavy)]

    def landing(u):  # V about the goal after the step, on the reference plant of each model
        return [L.at(t.propagate(x, u).next_state, goal) for t in truth]

    solver = OnlineSolver()
    u_nominal, u_heavy = solver.solve(x, goal).control, solver.solve(x, goal, params=heavy).control
    # a solve on one model misses the goal region under the other (measured: V = 0.143 and 0.128)
    assert landing(u_nominal)[1] > GOAL_V and landing(u_heavy)[0] > GOAL_V
    weights = model_weights([(5.0, (), None), (5.0, (0,), None)])  # equal evidence
    assert weights == pytest.approx([0.5, 0.5])
    hedged = solver.hedge(x, goal, u_nominal, list(zip(weights, (p, heavy))))
    assert max(landing(hedged)) <= GOAL_V, landing(hedged)  # measured: 0.035 and 0.040


@pytest.mark.slow
def test_adapting_never_loses_against_not_adapting_on_the_issues_scenario(policy):
    # the issue's: --from 5.8,1.7 --to 2.2,1.25 --plan-seed 300 --mass-factor 1.2 --push-sigma 0.2 --trials 20
    # --seed 9100 (there: online-adaptive 5 of 20, online 20 of 20)
    start, goal, seed = ISSUE_SCENARIOS[1]
    plan = build_planner(policy, ROBUST).plan(start, goal, seed=seed, include_tree=False)
    assert plan.found
    success = {}
    for name in ("online", "online-adaptive"):
        ex = Executor(make_controller(name, policy, goal, planner_config=ROBUST), plan, start, goal,
                      plant=Plant("reference", mass_factor=1.2), push_sigma=0.2)
        success[name] = ex.run(20, seed=9100)[0].success_rate
    assert success["online-adaptive"] >= success["online"], success
