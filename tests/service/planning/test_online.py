"""The online controllers in executions: Eqs. 5-7 solved at every measured apex state (workers/control_laws.py,
workers/online.py; the solver alone: tests/workers/test_online.py). The truth here is the plan the solutions
make, simulated again on the reference path, and the plant's own parameters."""

import numpy as np
import pytest

from service.planning.controllers import Controller, make_controller
from service.planning.execution import Executor, Plant
from service.planning.planners import PlannerConfig, build_planner
from service.planning.result import PlanResult
from tests.helpers import quick_policy
from workers.control_laws import OnlineLaw
from workers.online import OnlineOutcome

START, GOAL = (2.0, 1.3), (5.0, 1.3)


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return quick_policy(tmp_path_factory.mktemp("policy"))


@pytest.fixture(scope="module")
def plan(policy):
    r = build_planner(policy, config=PlannerConfig(planner="rrt-robust")).plan(START, GOAL, seed=1)
    assert r.found
    return r


def test_online_at_sigma_0_reproduces_a_plan_whose_controls_were_online_solutions(policy, plan):
    # the plan's controls replaced by the online solutions along it (on the nominal model)
    first = Executor(Controller(OnlineLaw(policy)), plan, START, GOAL, plant=Plant("fast"), hold=0).run(1)[1][0]
    steps = [s.model_copy(update={"state": tuple(r.state), "control": tuple(r.control), "next_state": tuple(r.next_state)})
             for s, r in zip(plan.steps, first.records)]
    optimal = PlanResult.model_validate({**plan.model_dump(), "steps": [s.model_dump() for s in steps]})
    again = Executor(Controller(OnlineLaw(policy)), optimal, START, GOAL, plant=Plant("reference"), hold=0).run(1)[1][0]
    executed = np.array([r.next_state for r in again.records])
    planned = np.array([s.next_state for s in optimal.steps])
    assert executed.shape == planned.shape
    assert np.abs(executed - planned).max() < 1e-5  # the solver's tolerance and the fast model's error
    assert all(r.decay_met and r.online_target is OnlineOutcome.TIGHT for r in again.records)


def test_online_trials_are_seeded_and_record_the_solve_per_step(policy, plan):
    runs = [Executor(make_controller("online", policy, GOAL), plan, START, GOAL, plant=Plant("fast"),
                     push_sigma=0.3).run(4, seed=s) for s in (5, 5)]
    (s1, t1), (s2, t2) = runs
    assert [[r.control for r in t.records] for t in t1] == [[r.control for r in t.records] for t in t2]
    assert all(r.solve_ms is not None and r.solve_ms > 0 and r.fallback is not None for t in t1 for r in t.records)
    assert s1.solve_ms_median > 0 and s1.solve_ms_p99 >= s1.solve_ms_median
    # the summary counts the steps whose solve fell back, as the records say
    assert s1.fallback_steps == sum(bool(r.fallback) for t in t1 for r in t.records)
    # the policy's controller records its time too, and no fallback (it does not solve)
    s3, t3 = Executor(make_controller("policy", policy, GOAL), plan, START, GOAL, plant=Plant("fast")).run(1)
    assert all(r.solve_ms is not None and r.fallback is None for r in t3[0].records)
    # online-replan: online controls, and replans when pushed out of the funnel
    s4, t4 = Executor(make_controller("online-replan", policy, GOAL, planner_config=PlannerConfig(planner="rrt-robust")),
                      plan, START, GOAL, plant=Plant("fast"), push_sigma=0.5).run(10, seed=3)
    assert s4.controller == "online-replan" and s4.mean_replans > 0
    assert all(r.online_target is not None for t in t4 for r in t.records)


@pytest.mark.parametrize("truth", [dict(mass_factor=1.2), dict(stiffness_factor=0.8)])
def test_online_adaptive_finds_the_plants_parameters_from_the_steps_it_has_seen(policy, plan, truth):
    # no pushes: the transitions are exact, and the fast plant is the model family the estimator fits
    ex = Executor(make_controller("online-adaptive", policy, GOAL), plan, START, GOAL, plant=Plant("fast", **truth),
                  hold=3)
    trial = ex.run(1)[1][0]
    assert trial.records[0].estimate == {"mass_factor": 1.0, "stiffness_factor": 1.0, "leg_factor": 1.0}
    assert all(r.estimate is not None for r in trial.records)  # recorded per step
    want = {"mass_factor": 1.0, "stiffness_factor": 1.0, "leg_factor": 1.0, **truth}
    assert trial.estimate == pytest.approx(want, abs=0.02), trial.estimate


def test_online_adaptive_leaves_the_leg_length_nominal_and_still_reaches_the_goal(policy, plan):
    # the leg length is not among the models it fits (workers/model/estimation.py, MODELS: a leg fitted to pushed steps
    # cost more trials than it saved); a shorter leg is met by the online law itself
    ex = Executor(make_controller("online-adaptive", policy, GOAL), plan, START, GOAL,
                  plant=Plant("fast", leg_factor=0.95), hold=0)
    summary, trials = ex.run(1)
    assert summary.success_rate == 1.0
    assert all(r.estimate["leg_factor"] == 1.0 for r in trials[0].records)
