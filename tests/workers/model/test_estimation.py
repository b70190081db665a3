"""The plant estimator (workers/model/estimation.py): the evidence a fit needs before it is trusted (BIC and the
model average, against their closed forms), and on a simulated plant: near nominal on pushes alone, the mass alone
on a heavier plant seen without noise. Its use by online-adaptive: tests/service/planning/test_goal_composition.py."""

from __future__ import annotations

import numpy as np
import pytest

from workers.model import DEFAULT_PARAMS, OrbitalLyapunov

L = OrbitalLyapunov()


def test_an_estimate_is_trusted_only_as_far_as_its_residuals_support_it():
    from workers.model.estimation import information_criterion, model_average

    # BIC = n ln(ss / n) + p ln n: a factor must cut the residuals by more than ln n buys
    assert information_criterion(2.0, 20, 0) == pytest.approx(20 * np.log(0.1))
    assert information_criterion(1.0, 20, 1) == pytest.approx(20 * np.log(0.05) + np.log(20))
    nominal, heavy = np.ones(3), np.array([1.2, 1.0, 1.0])
    # a fit that explains 20 residuals ten times better: its factors, all but exactly
    f, model = model_average([(information_criterion(10.0, 20, 0), (), nominal),
                              (information_criterion(1.0, 20, 1), (0,), heavy)])
    assert model == (0,) and f == pytest.approx(heavy, abs=1e-6)
    # one that explains them 5 % better, what noise does: BIC higher by ln 20 - 20 ln 1.05 = 2.02, weight
    # exp(-1.01) = 0.364 against the nominal model's 1, so a quarter of the way (0.2 x 0.364 / 1.364 = 0.053)
    f, model = model_average([(information_criterion(1.05, 20, 0), (), nominal),
                              (information_criterion(1.0, 20, 1), (0,), heavy)])
    assert model == () and f[0] == pytest.approx(1.0534, abs=1e-3)
    # equal evidence: halfway
    f, _ = model_average([(3.0, (), nominal), (3.0, (0,), heavy)])
    assert f == pytest.approx([1.1, 1.0, 1.0])


def test_the_estimator_stays_near_the_nominal_model_on_noise_and_adapts_to_a_real_error():
    from workers.model import HopperParams, make_propagator
    from workers.model.estimation import PlantEstimator
    from workers.online import OnlineSolver

    x0, fp = np.array([3.0, 1.45]), (3.5, 1.45)
    rng = np.random.default_rng(4)
    heavy = make_propagator("reference", HopperParams(m=DEFAULT_PARAMS.m * 1.2, g=DEFAULT_PARAMS.g,
                                                       l0=DEFAULT_PARAMS.l0, k=DEFAULT_PARAMS.k))
    nominal = make_propagator("reference", DEFAULT_PARAMS)
    solver = OnlineSolver()
    drift = []
    for trial in range(5):
        noisy, exact = PlantEstimator(), PlantEstimator()
        x = x0 + rng.normal(0, 0.1, 2) * (L.s1, L.s2)
        for _ in range(5):
            u = solver.solve(x, fp).control
            nxt = nominal.propagate(tuple(x), u).next_state
            push = rng.normal(0, 0.2, 2) * (L.s1, L.s2)
            noisy.observe(x, u, np.asarray(nxt) + push)  # the nominal plant, pushed: nothing to adapt to
            exact.observe(x, u, heavy.propagate(tuple(x), u).next_state)
            x = np.asarray(nxt) + push
        drift.append(float(np.max(np.abs(noisy.factors - 1.0))))
        # the heavier plant, seen without noise: its mass, and only its mass
        assert exact.model == (0,) and exact.factors == pytest.approx([1.2, 1.0, 1.0], abs=0.01)
    # noise alone moves the median trial's estimate by less than half the 20 % error it finds exactly (measured:
    # 0.052 of the largest factor)
    assert sorted(drift)[2] < 0.1, drift
