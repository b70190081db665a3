"""Executing plans on a plant: the feedback at work against pushes and model error."""

import numpy as np
import pytest

from service.planning.execution import Executor, Plant, push_of
from service.planning.rrt import PlannerConfig, RRTPlanner
from service.planning.verify import MAX_DEVIATION
from tests.helpers import quick_policy
from workers.model import OrbitalLyapunov


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return quick_policy(tmp_path_factory.mktemp("policy"))


@pytest.fixture(scope="module")
def plan(policy):
    p = RRTPlanner(policy, config=PlannerConfig(planner="rrt-robust"))
    r = p.plan((2.0, 1.3), (5.0, 1.3), seed=1)
    assert r.found
    return r


@pytest.mark.parametrize("controller", ["feedback", "open-loop", "replan"])
def test_without_pushes_or_model_error_an_execution_reproduces_the_plan(policy, plan, controller):
    ex = Executor(policy, plan, (2.0, 1.3), (5.0, 1.3), controller=controller, plant=Plant("reference"),
                  planner_config=PlannerConfig(planner="rrt-robust"))
    summary, trials = ex.run(2, seed=0)
    assert summary.success_rate == 1.0 and summary.mean_replans == 0
    for t in trials:
        planned = [s.next_state for s in plan.steps]
        executed = [r.next_state for r in t.records if r.phase == "plan"]
        assert len(executed) == len(planned)
        dev = np.abs(np.array(executed) - np.array(planned)).max()
        assert dev < MAX_DEVIATION  # the fast path's one-step error, compounded over the plan
        assert all(r.push == (0.0, 0.0) for r in t.records)


def test_pushes_are_seeded(policy, plan):
    runs = [Executor(policy, plan, (2.0, 1.3), (5.0, 1.3), plant=Plant("fast"), push_sigma=0.3).run(5, seed=s)[1]
            for s in (7, 7, 8)]
    pushes = [[r.push for t in run for r in t.records] for run in runs]
    assert pushes[0] == pushes[1] and pushes[0] != pushes[2]
    # each trial its own pushes
    assert runs[0][0].records[0].push != runs[0][1].records[0].push


def test_the_push_is_sigma_in_ellipse_units():
    L = OrbitalLyapunov()
    rng = np.random.default_rng(0)
    d = np.array([push_of(rng, 0.5, L) for _ in range(20000)])
    assert np.allclose(d.std(axis=0), [0.5 * L.s1, 0.5 * L.s2], rtol=0.03)
    # so E[V(x + delta; x)] = 2 sigma^2
    assert np.isclose(np.mean(L.value(d, (0.0, 0.0))), 2 * 0.25, rtol=0.05)


def test_a_push_out_of_the_valid_states_ends_a_trial_with_its_reason(policy, plan):
    summary, trials = Executor(policy, plan, (2.0, 1.3), (5.0, 1.3), plant=Plant("fast"),
                               push_sigma=2.0).run(60, seed=1)
    ended = [t for t in trials if t.reason]
    assert ended and all(not t.success for t in ended)
    assert any("outside the planning box" in t.reason for t in ended)
    assert any("not above the limit" in t.reason or "outside" in t.reason for t in ended)
    assert sum(summary.failures.values()) == len(ended)


def test_a_plant_with_other_parameters(policy, plan):
    assert Plant(mass_factor=1.1, stiffness_factor=0.9, leg_factor=1.05).params.as_tuple()[:4] == (88.0, 10.0, 1.05,
                                                                                                    28800.0)
    light = Executor(policy, plan, (2.0, 1.3), (5.0, 1.3), plant=Plant("fast", mass_factor=0.9)).run(1)[1][0]
    exact = Executor(policy, plan, (2.0, 1.3), (5.0, 1.3), plant=Plant("fast")).run(1)[1][0]
    assert light.records[0].next_state != exact.records[0].next_state


def test_replan_when_a_push_leaves_the_funnel(policy, plan):
    summary, trials = Executor(policy, plan, (2.0, 1.3), (5.0, 1.3), controller="replan", plant=Plant("fast"),
                               push_sigma=0.5, planner_config=PlannerConfig(planner="rrt-robust")).run(20, seed=3)
    assert summary.mean_replans > 0
    assert max(t.replans for t in trials) <= 10
    with pytest.raises(ValueError, match="controller must be one of"):
        Executor(policy, plan, (2.0, 1.3), (5.0, 1.3), controller="pid")
