"""Planning and execution paths no other test reaches, each against truth computed here: SST's three
endings (time budget, max_nodes, the branch-and-bound exit) and SST on verified funnels; an execution's
summary recomputed from its trials' steps (success after the hold, largest V, median steps); a trial
that ends on a failed step (the reference path fails it too); the replanning controller's "pushed into
the goal region" branch and its cap MAX_REPLANS (the online solver's middle tier, the paper's bound:
tests/workers/test_online.py)."""

import math

import numpy as np
import pytest

from service.planning import controllers
from service.planning.controllers import Controller, Replan, StepTarget, make_controller
from service.planning.execution import Executor, Plant
from service.planning.goal import GOAL_V
from service.planning.planners import PlannerConfig, SSTOptions, build_planner
from service.planning.space import VerifiedFunnels
from service.planning.termination import Termination
from tests.fitted import fitted_policy
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.model.reference import step_reference

L = OrbitalLyapunov()
START, GOAL = (2.0, 1.3), (5.0, 1.3)
ROBUST = PlannerConfig(planner="rrt-robust")


@pytest.fixture(scope="module")
def policy():
    return fitted_policy()


@pytest.fixture(scope="module")
def plan(policy):
    r = build_planner(policy, config=ROBUST).plan(START, GOAL, seed=1)
    assert r.found
    return r


def sst(policy, funnels=None, **options):
    return build_planner(policy, config=PlannerConfig(planner="sst", funnels=funnels, options=SSTOptions(**options)))


# --------------------------------------------------------------------------- SST
def test_sst_with_no_time_left_answers_time_budget_exceeded_before_its_first_iteration(policy):
    r = sst(policy).plan(START, GOAL, seed=0, termination=Termination(time_budget_ms=0.0))
    assert r.status == "time_budget_exceeded" and not r.found and r.iterations == 0
    assert r.closest is not None and r.closest.state == START  # the start is the only node


def test_sst_stops_when_its_tree_holds_max_nodes(policy):
    term = Termination(max_nodes=5, max_iterations=10_000)
    r = sst(policy).plan(START, GOAL, seed=0, termination=term, include_tree=True)
    assert r.iterations < 10_000  # the tree filled up, not the iterations
    assert len(r.tree) == 6  # the start and the five nodes (SST keeps its pruned tree)
    parents = [n.parent for n in r.tree]
    assert parents[0] == -1 and all(0 <= p < i for i, p in enumerate(parents) if i)


def test_sst_stops_when_nothing_left_can_beat_its_best_plan(policy):
    # one step from a start inside the goal's funnel is the fewest steps there can be: after it, no node
    # can beat its cost (a plan costs at least one more step), so the loop ends at its first iteration
    start, goal = (3.0, 1.5), (3.0 + math.sqrt(0.5) * L.s1, 1.5)
    r = sst(policy, objective="steps").plan(start, goal, seed=0, termination=Termination(max_iterations=400))
    assert r.found and r.n_steps == 1 and r.iterations == 1 and r.status == "found"


def test_sst_on_verified_funnels_keeps_every_node_inside_its_funnels_level(policy):
    points = tuple((float(a), float(b)) for a in np.linspace(0.5, 6.5, 13) for b in np.linspace(1.05, 2.0, 7))
    level = 0.3
    funnels = VerifiedFunnels(points=points, levels=(level,) * len(points))
    r = sst(policy, funnels=funnels).plan(START, GOAL, seed=0, termination=Termination(max_iterations=2000))
    assert r.found and r.funnels == "verified"
    assert all(s.funnel_level == level for s in r.steps)
    for i, s in enumerate(r.steps):  # each node in the funnel it uses; a finishing last step's in the goal's own
        inside = L.at(s.state, s.fixed_point) <= level + 1e-9
        finishing = i == len(r.steps) - 1 and L.at(s.fixed_point, GOAL) <= GOAL_V and L.at(s.state, GOAL) <= level
        assert inside or finishing, (i, s)
    assert L.at(r.steps[-1].next_state, GOAL) <= GOAL_V
    # every fixed point used has a verified point within the funnels' radius (ellipse units)
    for s in r.steps:
        assert min(math.hypot((s.fixed_point[0] - a) / L.s1, (s.fixed_point[1] - b) / L.s2) for a, b in points) <= 1


# --------------------------------------------------------------------------- executions
def test_an_executions_summary_is_what_its_trials_steps_say(policy, plan):
    # a lighter robot than the model: the plan ends off the goal, and the hold (the policy towards it) brings it in
    ex = Executor(make_controller("policy", policy, GOAL), plan, START, GOAL, plant=Plant("fast", mass_factor=0.9),
                  push_sigma=0.1, hold=3)
    summary, trials = ex.run(6, seed=0)
    after_hold = []
    for t in trials:  # each trial's outcome from the V of its own steps' states, recomputed
        planned = [r for r in t.records if r.phase == "plan"]
        if t.reason:
            after_hold.append(False)
            continue
        end_of_plan = planned[-1].next_state if planned else START
        end = t.records[-1].next_state if t.records else START
        assert t.success == (L.at(end_of_plan, GOAL) <= GOAL_V)
        after_hold.append(L.at(end, GOAL) <= GOAL_V)
        assert (len(t.records) > len(planned)) == (L.at(end_of_plan, GOAL) > GOAL_V)  # held only when off the goal
    assert [t.success_after_hold for t in trials] == after_hold
    assert summary.success_after_hold_rate == pytest.approx(np.mean(after_hold), abs=1e-15)
    vs = [L.at(r.next_state, r.fixed_point) for t in trials for r in t.records if r.next_state is not None]
    assert summary.largest_v == pytest.approx(max(vs), rel=1e-12)
    assert summary.median_steps == np.median([len(t.records) for t in trials])
    # the case the hold is for happened: a trial off the goal at the plan's end that the hold brought in
    assert any(not t.success and t.success_after_hold for t in trials)


class Kick(Controller):
    """A foot angle far past any the policy gives: the leg meets the ground at once."""

    name = "kick"
    CONTROL = (1.4, 0.0, 0.0)

    def control(self, x, target):
        return self.CONTROL


def test_a_trial_ends_on_a_failed_step_with_its_reason(plan):
    status, _ = step_reference(*START, *Kick.CONTROL, DEFAULT_PARAMS)
    assert status != 0  # the reference path fails this step too
    summary, trials = Executor(Kick(), plan, START, GOAL, plant=Plant("reference")).run(2, seed=0)
    for t in trials:
        assert t.reason.startswith("step 1 failed: ") and t.steps == 1
        assert not t.success and not t.success_after_hold and t.v_goal is None and t.largest_v is None
        assert t.records[0].next_state is None and t.records[0].control == Kick.CONTROL
    assert summary.failures == {"a step failed": 2} and summary.success_rate == 0.0 and summary.largest_v is None


def test_a_replanning_trial_pushed_into_the_goal_region_stops_there(policy, plan):
    # measured in the goal region, far outside the plan's first funnel: nothing is left to do, no replan
    at_goal = (GOAL[0] + 0.2 * L.s1, GOAL[1])
    assert L.at(at_goal, GOAL) <= GOAL_V and L.at(at_goal, plan.steps[0].fixed_point) > 1.0
    replan = make_controller("replan", policy, GOAL, planner_config=ROBUST)
    (t,) = Executor(replan, plan, at_goal, GOAL, plant=Plant("fast")).run(1, seed=0)[1]
    assert t.success and t.success_after_hold and t.steps == 0 and t.replans == 0
    assert t.v_goal == pytest.approx(L.at(at_goal, GOAL))
    # the policy's controller, which does not revise, takes the plan's first step from there
    (f,) = Executor(make_controller("policy", policy, GOAL), plan, at_goal, GOAL, plant=Plant("fast")).run(1)[1]
    assert f.steps > 0


def test_a_trial_replans_at_most_max_replans_times(policy, plan, monkeypatch):
    c = Replan(policy, GOAL, planner_config=ROBUST, budget_ms=1.0)
    c.start_trial(np.random.default_rng(0))
    calls = []
    real = c.planner.plan
    monkeypatch.setattr(c.planner, "plan", lambda *a, **k: calls.append(1) or real(*a, **k))
    away = (START[0], START[1] + 0.5)  # outside the first step's funnel and far from the goal
    targets = [StepTarget(tuple(s.fixed_point), tuple(s.control)) for s in plan.steps]
    assert L.at(away, targets[0].fixed_point) > c.replan_v and L.at(away, GOAL) > GOAL_V
    for _ in range(controllers.MAX_REPLANS + 5):
        c.revise(away, 0, targets)
    assert len(calls) == controllers.MAX_REPLANS == c.replans == c.record()["replans"]
