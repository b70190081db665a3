"""The online controller: Eqs. 5-7 solved at every measured apex state (workers/online.py).
The truth here is an independent simulation of the step the control makes (the reference path at
rtol 1e-12), and the main job's own solver on the same initial condition."""

import numpy as np
import pytest

from service.planning.controllers import OnlineController, make_controller
from service.planning.execution import Executor, Plant
from workers.online import ONLINE_DECAY, OnlineSolver
from service.planning.result import PlanResult
from service.planning.planners import PlannerConfig, build_planner
from tests.helpers import quick_policy
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.model.reference import step_reference

START, GOAL = (2.0, 1.3), (5.0, 1.3)
L = OrbitalLyapunov()


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return quick_policy(tmp_path_factory.mktemp("policy"))


@pytest.fixture(scope="module")
def plan(policy):
    r = build_planner(policy, config=PlannerConfig(planner="rrt-robust")).plan(START, GOAL, seed=1)
    assert r.found
    return r


def _states_in_ellipse(fp, n, seed=0, scale=1.0):
    rng = np.random.default_rng(seed)
    a, r = rng.uniform(0, 2 * np.pi, n), np.sqrt(rng.uniform(0.05, 1.0, n)) * scale
    x = np.c_[fp[0] + r * L.s1 * np.cos(a), fp[1] + r * L.s2 * np.sin(a)]
    return x[x[:, 1] > DEFAULT_PARAMS.l0 + 0.02]


def test_an_online_control_meets_its_decay_on_an_independent_simulation_of_the_step():
    solver, fp = OnlineSolver(), (3.5, 1.3)
    for x in _states_in_ellipse(fp, 12):
        out = solver.solve(x, fp)
        assert out.target == "tight" and out.decay_met and not out.fallback
        status, v = step_reference(*x, *out.control, DEFAULT_PARAMS)
        assert status == 0
        v_ref = float(L.value(np.array([v["next_xdot"], v["next_y"]]), fp))
        # the tight target on the nominal model; the reference path agrees to the fast model's error
        assert v_ref <= ONLINE_DECAY * out.v_now * (1 + 1e-4) + 1e-9
        assert v_ref == pytest.approx(out.v_next, rel=1e-4, abs=1e-9)


def test_where_the_tight_decay_cannot_be_met_it_falls_back_to_the_papers_then_to_the_smallest_v():
    solver = OnlineSolver()
    # from a crawl at the ground towards a fast, high cycle no step gets within the bound: the fallback
    out = solver.solve((0.3, 1.05), (6.5, 1.9))
    assert out.fallback and not out.decay_met and out.v_next is not None
    assert out.v_next < 0.5 * out.v_now  # still the smallest V it found: far below where it started
    # never worse than the policy-free starts: the passive cycle's control from there is no better
    from workers.online import predict

    _, v_passive, _ = predict((0.3, 1.05), (6.5, 1.9), (solver.theta_star((6.5, 1.9)), 0.0, 0.0))
    assert v_passive is not None and out.v_next <= v_passive
    # at the fixed point itself: its own passive control
    at = solver.solve((3.5, 1.3), (3.5, 1.3))
    assert at.target == "fixed point" and at.control == (pytest.approx(solver.theta_star((3.5, 1.3))), 0.0, 0.0)


def test_online_at_sigma_0_reproduces_a_plan_whose_controls_were_online_solutions(policy, plan):
    # the plan's controls replaced by the online solutions along it (on the nominal model)
    first = Executor(OnlineController(policy), plan, START, GOAL, plant=Plant("fast"), hold=0).run(1)[1][0]
    steps = [s.model_copy(update={"state": tuple(r.state), "control": tuple(r.control), "next_state": tuple(r.next_state)})
             for s, r in zip(plan.steps, first.records)]
    optimal = PlanResult.model_validate({**plan.model_dump(), "steps": [s.model_dump() for s in steps]})
    again = Executor(OnlineController(policy), optimal, START, GOAL, plant=Plant("reference"), hold=0).run(1)[1][0]
    executed = np.array([r.next_state for r in again.records])
    planned = np.array([s.next_state for s in optimal.steps])
    assert executed.shape == planned.shape
    assert np.abs(executed - planned).max() < 1e-5  # the solver's tolerance and the fast model's error
    assert all(r.decay_met and r.online_target == "tight" for r in again.records)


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
    s3, t3 = Executor(make_controller("feedback", policy, GOAL), plan, START, GOAL, plant=Plant("fast")).run(1)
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
    # the leg length is not among the models it fits (workers/online.py, MODELS: a leg fitted to pushed steps
    # cost more trials than it saved); a shorter leg is met by the online law itself
    ex = Executor(make_controller("online-adaptive", policy, GOAL), plan, START, GOAL,
                  plant=Plant("fast", leg_factor=0.95), hold=0)
    summary, trials = ex.run(1)
    assert summary.success_rate == 1.0
    assert all(r.estimate["leg_factor"] == 1.0 for r in trials[0].records)


def test_on_a_fixed_point_without_a_cycle_the_fallback_minimises_v_without_dividing_by_zero():
    import warnings

    # (0, 1.5): standing still has no hopping cycle; V_k = 0 there, so the search's V_k+1 / V_k was 0/0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = OnlineSolver().solve((0.0, 1.5), (0.0, 1.5))
    assert out.fallback and out.v_now == 0.0 and out.v_next is not None and out.v_next < 1e-3
