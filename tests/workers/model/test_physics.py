"""Physical invariants and failure reasons of the apex-to-apex map."""

import math

import numpy as np
import pytest

from workers.model import HopperParams, StepStatus, apex_map
from workers.model.robot import PAPER, SMALL, similarity

P = HopperParams()


def _apex_energy(x, p=P):
    return 0.5 * p.m * x[:, 0] ** 2 + p.m * p.g * x[:, 1]


@pytest.mark.parametrize("method,tol", [("reference", 1e-9), ("fast", 1e-7)])
def test_passive_step_conserves_apex_energy(method, tol):
    rng = np.random.default_rng(3)
    n = 40 if method == "reference" else 2000
    x = np.c_[rng.uniform(0.5, 7.0, n), rng.uniform(1.05, 2.0, n)]
    u = np.c_[rng.uniform(0.0, 0.5, n), np.zeros(n), np.zeros(n)]
    b = apex_map(x, u, method=method)
    ok = b.ok
    assert ok.mean() > 0.8  # the rest touch down below the apex or fail: other tests
    e0, e1 = _apex_energy(x[ok]), _apex_energy(b.next_states[ok])
    assert np.abs(e1 / e0 - 1).max() < tol


def test_pushing_adds_and_braking_removes_energy():
    x = np.array([[3.0, 1.5], [3.0, 1.5]])
    u = np.array([[0.227, 0.0, 800.0], [0.227, 800.0, 0.0]])
    b = apex_map(x, u)
    e0, e1 = _apex_energy(x), _apex_energy(b.next_states)
    assert e1[0] > e0[0]  # P_r acts while the leg extends: positive work
    assert e1[1] < e0[1]  # P_c acts while the leg shortens: negative work


@pytest.mark.parametrize("robot", [PAPER, PAPER.scaled(2.3, 7.0, "big"), SMALL], ids=lambda r: r.name)
def test_fast_path_agrees_with_reference(robot):
    # the paper's states and controls in the robot's units (issue 31: the accuracy is the same in its own units)
    units = similarity(PAPER, robot)
    rng = np.random.default_rng(11)
    n = 60
    x = np.c_[rng.uniform(1.0, 7.0, n), rng.uniform(1.1, 1.9, n)] * [units.speed, units.length]
    u = np.c_[rng.uniform(0.1, 0.45, n), rng.uniform(0, 1500, n), rng.uniform(0, 1500, n)] * [1.0, units.force,
                                                                                                units.force]
    p = robot.params
    f, r = apex_map(x, u, p), apex_map(x, u, p, method="reference")
    np.testing.assert_array_equal(f.status, r.status)
    ok = r.ok
    assert ok.sum() > 40
    err = np.abs(f.next_states[ok] - r.next_states[ok]) / [units.speed, units.length]
    assert err.max() < 1e-7
    assert np.abs(f.mcot[ok] / r.mcot[ok] - 1).max() < 1e-5
    # the threaded kernel gives the very same numbers
    t = apex_map(x, u, p, parallel=True)
    np.testing.assert_array_equal(t.next_states, f.next_states)


FAILURES = [
    # (status, state, control, params)
    (StepStatus.APEX_BELOW_TOUCHDOWN, (2.0, 0.9), (0.1, 0.0, 0.0), P),
    (StepStatus.APEX_BELOW_TOUCHDOWN, (2.0, np.cos(0.3)), (0.3, 0.0, 0.0), P),  # exactly at touchdown height
    (StepStatus.HIT_GROUND, (2.0, 1.3), (0.1, 0.0, 0.0), HopperParams(k=100.0)),  # a leg too soft to stop the fall
    (StepStatus.NO_MIDSTANCE, (2.0, 1.3), (0.16, 0.0, 0.0), HopperParams(t_max=0.05)),  # compression lasts 0.084 s
    (StepStatus.NO_TAKEOFF, (2.0, 1.3), (0.16, 0.0, 0.0), HopperParams(t_max=0.12)),  # stance lasts 0.168 s
    (StepStatus.NO_UPWARD_VELOCITY, (6.5, 1.83), (0.14, 1500.0, -1200.0), P),  # pulling in during restitution
]


@pytest.mark.parametrize("method", ["fast", "reference"])
@pytest.mark.parametrize("status,x,u,params", FAILURES, ids=[f[0].name for f in FAILURES])
def test_failure_reasons(method, status, x, u, params):
    b = apex_map([x, (2.0, 1.3)], [u, (0.1603, 0.0, 0.0)], params if status != StepStatus.HIT_GROUND else params,
                 method=method)
    assert StepStatus(int(b.status[0])) == status
    assert b.reasons()[0] == status.reason and status.reason != "ok"
    assert np.isnan(b.next_states[0]).all() and np.isnan(b.mcot[0])  # a failed row never carries numbers


def test_every_status_has_a_message():
    assert len({s.reason for s in StepStatus}) == len(StepStatus)


@pytest.mark.parametrize("states,controls,message", [
    (np.zeros((3, 3)), np.zeros((3, 3)), r"states must have shape \(N, 2\), got \(3, 3\)"),
    (np.zeros((3, 2)), np.zeros((3, 2)), r"controls must have shape \(N, 3\)"),
    (np.zeros((3, 2)), np.zeros((2, 3)), "states has 3 rows but controls has 2"),
    ([[2.0, 1.3], [2.0, np.nan]], [[0.1, 0, 0]] * 2, "states row 1 column 1 is not a finite number"),
    ([[2.0, 1.3]], [[0.1, np.inf, 0]], "controls row 0 column 1 is not a finite number"),
])
def test_malformed_input_is_rejected(states, controls, message):
    with pytest.raises(ValueError, match=message):
        apex_map(states, controls)


def test_bad_params_rejected():
    with pytest.raises(ValueError, match="HopperParams.m"):
        HopperParams(m=-1.0)


@pytest.mark.parametrize("method", ["fast", "reference"])
def test_hop_in_place_has_infinite_cost_of_transport(method):
    b = apex_map([0.0, 1.3], [0.0, 0.0, 0.0], method=method)
    assert b.ok[0] and b.distance[0] == 0.0 and np.isinf(b.mcot[0])
    assert abs(b.next_states[0, 1] - 1.3) < 1e-7  # passive: back to the same height


def test_kernel_status_codes_equal_the_enum():
    from workers.model import fast

    codes = (fast._OK, fast._APEX_BELOW_TD, fast._HIT_GROUND, fast._NO_MIDSTANCE, fast._NO_TAKEOFF, fast._NO_UPWARD)
    assert codes == tuple(s.value for s in StepStatus)


@pytest.mark.parametrize("method, tol", [("fast", 1e-7), ("reference", 1e-10)])
def test_propagators_reproduce_the_paper_table(method, tol):
    # against the paper authors' own rows, not the apex_map the propagators also serve
    from workers.model import make_propagator
    from workers.reference_data import load_table

    t = load_table("paper_table.csv")
    prop = make_propagator(method)
    for i in (30, 250, 500, 734):
        step = prop.propagate((t["xdot"][i], t["y"][i]), (t["theta"][i], t["p_c"][i], t["p_r"][i]))
        assert step.status == StepStatus.OK
        assert step.next_state == pytest.approx((t["next_xdot"][i], t["next_y"][i]), abs=tol)
        assert step.mcot == pytest.approx(t["mcot"][i], rel=1e-6)
        # Eq. 8 read backwards: the energy is MCOT x m g x distance, with the table's MCOT
        p = prop.params
        assert step.energy == pytest.approx(t["mcot"][i] * p.m * p.g * step.distance, rel=1e-6) and step.distance > 0
    failed = prop.propagate((2.0, 0.9), (0.1, 0.0, 0.0))
    assert failed.next_state is None and failed.status == StepStatus.APEX_BELOW_TOUCHDOWN and math.isnan(failed.energy)
    with pytest.raises(ValueError, match="method must be one of 'fast', 'reference'"):
        make_propagator("euler")
