"""Control laws (workers/control_laws.py): the control at a state towards a fixed point, one name each. The
truth here is the policy called by itself, the solver's own answer from the policy's start, and the
estimator's nominal model."""

import numpy as np
import pytest

from tests.fitted import fitted_policy
from workers.control_laws import FUNNEL_LAWS, LAWS, AdaptiveOnlineLaw, OnlineLaw, PolicyLaw, make_law
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.online import OnlineSolver

L = OrbitalLyapunov()
FP = (3.5, 1.3)
STATES = np.array([[3.2, 1.35], [3.7, 1.26], [3.45, 1.33]])


@pytest.fixture(scope="module")
def policy():
    return fitted_policy()


def test_one_registry_names_each_law_and_the_funnels_verify_those_that_do_not_learn():
    assert list(LAWS) == ["policy", "online", "online-adaptive"]
    assert FUNNEL_LAWS == ("policy", "online")
    with pytest.raises(ValueError, match="control law must be one of policy, online, online-adaptive, got 'pid'"):
        make_law("pid", None)


def test_the_policy_law_is_the_policy_at_the_state_one_at_a_time_and_batched(policy):
    law = make_law("policy", policy)
    assert isinstance(law, PolicyLaw) and not law.solves
    xi = np.tile(FP, (len(STATES), 1))
    direct = policy(xi, STATES)
    assert np.array_equal(law.batch(xi, STATES), direct)
    for x, u in zip(STATES, direct):
        assert law.control(x, FP) == pytest.approx(tuple(u), rel=1e-12)
    assert law.step_record() == {} and law.record() == {}


def test_the_online_law_solves_from_the_policys_control_with_its_hint_wired_once(policy):
    law = make_law("online", policy)
    assert isinstance(law, OnlineLaw) and law.solves
    # the hint: the policy's foot angle at the fixed point itself
    assert law.solver.theta_hint(FP) == float(policy(np.array([FP]), np.array([FP]))[0, 0])
    # its control: the solver's own from the policy's control, as a solver built here answers it
    here = OnlineSolver(theta_hint=lambda fp: float(policy(np.array([fp]), np.array([fp]))[0, 0]))
    for x in STATES:
        want = here.solve(x, FP, warm=policy(np.array(FP), x)[0])
        assert law.control(x, FP) == want.control
        assert law.step_record() == {"fallback": want.fallback, "online_target": want.target}
    # batched (the funnels job's form): the same solves, from the batch of the policy's controls (a batch's matrix
    # product differs from one row's in the last bits, and the solve from there lands 1e-10 relative apart: measured)
    xi = np.tile(FP, (len(STATES), 1))
    assert law.batch(xi, STATES) == pytest.approx(np.array([law.control(x, FP) for x in STATES]), rel=1e-8, abs=1e-9)


def test_the_adaptive_law_learns_within_a_trial_and_forgets_at_the_next(policy):
    from workers.model import HopperParams, make_propagator

    law = make_law("online-adaptive", policy)
    assert isinstance(law, AdaptiveOnlineLaw) and law.learns
    nominal = {"mass_factor": 1.0, "stiffness_factor": 1.0, "leg_factor": 1.0}
    heavy = make_propagator("fast", HopperParams(m=DEFAULT_PARAMS.m * 1.2, g=DEFAULT_PARAMS.g, l0=DEFAULT_PARAMS.l0,
                                                 k=DEFAULT_PARAMS.k))
    law.start_trial()
    x = (3.2, 1.35)
    for _ in range(3):
        u = law.control(x, FP)
        x = heavy.propagate(x, u).next_state
    law.control(x, FP)  # observes the third step
    assert law.record()["estimate"]["mass_factor"] == pytest.approx(1.2, abs=0.02)
    assert law.step_record()["estimate"] == law.record()["estimate"]
    law.start_trial()
    assert law.record() == {"estimate": nominal}


def test_without_a_policy_the_hint_is_the_middle_of_the_fast_scans_bracket_kept_per_fixed_point():
    from workers.control_laws import bracketed_theta, online_solver
    from workers.model import DEFAULT_PARAMS, bracket_limit_cycles

    solver = online_solver(None)
    for fp in ((2.0, 1.3), (3.0, 1.5), (1.2, 1.1)):
        lo, hi = bracket_limit_cycles([fp])[0]
        assert solver.theta_hint(fp) == bracketed_theta(fp, DEFAULT_PARAMS) == 0.5 * (lo + hi)
    assert bracketed_theta((-1.0, 1.3), DEFAULT_PARAMS) == 0.2  # no cycle: the solver's plain start
