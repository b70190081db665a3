"""Executing plans on a plant: the feedback at work against pushes and model error."""

import numpy as np
import pytest

from service.planning.controllers import CONTROLLERS, Controller, Follow, Replan, make_controller
from service.planning.execution import Executor, Plant, push_of
from service.planning.planners import PlannerConfig, build_planner
from tests.helpers import quick_policy
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.model.reference import step_reference

START, GOAL = (2.0, 1.3), (5.0, 1.3)
ROBUST = PlannerConfig(planner="rrt-robust")


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return quick_policy(tmp_path_factory.mktemp("policy"))


@pytest.fixture(scope="module")
def plan(policy):
    p = build_planner(policy, config=PlannerConfig(planner="rrt-robust"))
    r = p.plan((2.0, 1.3), (5.0, 1.3), seed=1)
    assert r.found
    return r


def _executor(policy, plan, controller="policy", **kw):
    return Executor(make_controller(controller, policy, GOAL, planner_config=ROBUST), plan, START, GOAL, **kw)


def _reference_path(x, controls):
    """The plan's controls re-simulated with the reference path itself (rtol 1e-12), not the executor's plant."""
    out = []
    for u in controls:
        status, v = step_reference(*x, *u, DEFAULT_PARAMS)
        assert status == 0
        x = (v["next_xdot"], v["next_y"])
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize("controller", ["policy", "open-loop", "replan"])
def test_without_pushes_or_model_error_an_execution_reproduces_the_plan(policy, plan, controller):
    summary, trials = _executor(policy, plan, controller, plant=Plant("reference")).run(2, seed=0)
    assert summary.success_rate == 1.0 and summary.mean_replans == 0 and summary.controller == controller
    truth = _reference_path(START, [s.control for s in plan.steps])
    for t in trials:
        executed = np.array([r.next_state for r in t.records if r.phase == "plan"])
        assert executed.shape == truth.shape
        if controller == "open-loop":  # the planned controls on the plant (rtol 1e-10) against the 1e-12 path
            assert np.abs(executed - truth).max() < 1e-8
        else:  # the policy at states 1e-8 off the plan's: the fast model's measured error, compounded
            assert np.abs(executed - truth).max() < 1e-5
        assert all(r.push == (0.0, 0.0) for r in t.records)
        assert all(r.decay_met == (r.v_next <= 0.1 * r.v_before + 1e-15) for r in t.records)


def test_pushes_are_seeded(policy, plan):
    runs = [_executor(policy, plan, plant=Plant("fast"), push_sigma=0.3).run(5, seed=s)[1]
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
    summary, trials = _executor(policy, plan, plant=Plant("fast"), push_sigma=2.0).run(60, seed=1)
    ended = [t for t in trials if t.reason]
    assert ended and all(not t.success for t in ended)
    assert any("outside the planning box" in t.reason for t in ended)
    # below the box's floor (y = 1 = l0) a push is outside the box; on a plant with a longer leg it
    # can land inside the box and below that leg's length
    long_leg = _executor(policy, plan, plant=Plant("fast", leg_factor=1.2), push_sigma=1.0).run(30, seed=1)[1]
    assert any("is not above the limit 1.2 m (the leg length l0)" in t.reason for t in long_leg)
    assert sum(summary.failures.values()) == len(ended)


def test_a_plant_with_other_parameters(policy, plan):
    assert Plant(mass_factor=1.1, stiffness_factor=0.9, leg_factor=1.05).params.as_tuple()[:4] == (88.0, 10.0, 1.05,
                                                                                                    28800.0)
    light = _executor(policy, plan, plant=Plant("fast", mass_factor=0.9)).run(1)[1][0]
    exact = _executor(policy, plan, plant=Plant("fast")).run(1)[1][0]
    assert light.records[0].next_state != exact.records[0].next_state


def test_replan_when_a_push_leaves_the_funnel(policy, plan, monkeypatch):
    from service.planning import controllers

    summary, trials = _executor(policy, plan, "replan", plant=Plant("fast"), push_sigma=0.5).run(20, seed=3)
    assert summary.mean_replans > 0
    assert max(t.replans for t in trials) <= controllers.MAX_REPLANS
    # the cap is reached and holds: below what these trials replanned, no trial replans more than it
    most = max(t.replans for t in trials)
    assert most >= 2, [t.replans for t in trials]
    monkeypatch.setattr(controllers, "MAX_REPLANS", most - 1)
    capped = _executor(policy, plan, "replan", plant=Plant("fast"), push_sigma=0.5).run(20, seed=3)[1]
    assert max(t.replans for t in capped) == most - 1
    with pytest.raises(ValueError, match="controller must be one of"):
        make_controller("pid", policy, GOAL)


def test_controllers_are_parts_the_executor_runs_alike(policy, plan):
    from workers.control_laws import AdaptiveOnlineLaw, OnlineLaw, PolicyLaw

    assert set(CONTROLLERS) == {"policy", "open-loop", "replan", "online", "online-replan", "online-adaptive"}
    fb, ol, rp, on, orp, ad = (make_controller(n, policy, GOAL, planner_config=ROBUST) for n in CONTROLLERS)
    # each a law (none: open loop) and how it follows the plan
    assert [type(c.law) for c in (fb, ol, rp, on, orp, ad)] == [PolicyLaw, type(None), PolicyLaw, OnlineLaw, OnlineLaw,
                                                               AdaptiveOnlineLaw]
    assert [type(c.following) for c in (fb, ol, rp, on, orp, ad)] == [Follow, Follow, Replan, Follow, Replan, Follow]
    assert [c.name for c in (fb, ol, rp, on, orp, ad)] == list(CONTROLLERS)
    # the old name of the policy's controller is the same controller
    old = make_controller("feedback", policy, GOAL)
    assert old.name == "policy" and type(old.law) is PolicyLaw and type(old.following) is Follow
    step = plan.steps[1]
    from service.planning.controllers import StepTarget

    target = StepTarget(step.fixed_point, step.control)
    assert ol.control(step.state, target) == tuple(step.control)  # replayed
    u = policy(np.asarray(step.fixed_point), np.asarray(step.state))[0]
    assert fb.control(step.state, target) == pytest.approx(tuple(u), abs=0)  # the policy, at the measured state
    assert rp.following.replan_v == pytest.approx(0.5)  # the funnel rrt-robust composed: half the region

    class Passive(Controller):
        """A controller added beside the others: the executor runs it without knowing its name."""

        name = "passive"

        def control(self, x, target):
            return (0.2, 0.0, 0.0)

    summary, trials = Executor(Passive(), plan, START, GOAL, plant=Plant("fast"), hold=0).run(1)
    assert summary.controller == "passive" and all(r.control == (0.2, 0.0, 0.0) for r in trials[0].records)
