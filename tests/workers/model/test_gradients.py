"""The exact derivatives of the fast path (forward sensitivities through every RK4 step and every
event location) against central differences of the same model."""

import numpy as np
import pytest

from workers.model import DEFAULT_PARAMS, fast

P = DEFAULT_PARAMS.as_tuple()
SCALE = np.array([1.0, 1000.0, 1000.0])  # compare per rad, per kN


def _values(x, u):
    out = np.empty(fast.N_OUT)
    status = fast.step_one(x[0], x[1], *u, *P, fast.DEFAULT_DT, out)
    return status, np.array([out[fast.OUT_NEXT_XDOT], out[fast.OUT_NEXT_Y], out[fast.OUT_MCOT]]), out


def _central(x, u, c, h):
    up, dn = u.copy(), u.copy()
    up[c] += h
    dn[c] -= h
    (sp, vp, _), (sm, vm, _) = _values(x, up), _values(x, dn)
    return None if sp or sm else (vp - vm) / (2 * h)


def test_exact_gradients_match_central_differences():
    rng = np.random.default_rng(7)
    out, grad = np.empty(fast.N_OUT), np.empty((fast.N_GRAD, 3))
    phi_h, gz = fast.sensitivity_work()
    worst, n = 0.0, 0
    for _ in range(400):
        x = (rng.uniform(0.5, 7.0), rng.uniform(0.95, 1.95))
        u = np.array([rng.uniform(-0.4, 0.6), rng.uniform(0, 4000), rng.uniform(0, 4000)])
        status = fast.step_one_with_gradient(x[0], x[1], *u, *P, fast.DEFAULT_DT, out, grad, phi_h, gz)
        s0, values, plain = _values(x, u)
        assert status == s0
        if status != 0 or plain[fast.OUT_DISTANCE] <= 0:
            assert status != 0 or np.isfinite(grad).all()
            continue
        np.testing.assert_array_equal(out, plain)  # the same numbers with or without derivatives
        fd = np.zeros((3, 3))
        steps = (1e-6, 1e-2, 1e-2)
        parts = [(_central(x, u, c, h), _central(x, u, c, h / 2)) for c, h in enumerate(steps)]
        if any(a is None or b is None for a, b in parts):
            continue  # a neighbour fails: the map is not smooth there
        for c, (a, b) in enumerate(parts):
            fd[:, c] = (4 * b - a) / 3  # Richardson: central differences without their h^2 error
        err = np.abs((grad - fd) * SCALE).max(axis=1) / np.abs(fd * SCALE).max(axis=1)
        worst = max(worst, float(err.max()))
        n += 1
    assert n >= 250
    assert worst <= 1e-6, worst


def test_a_failed_step_has_no_gradient():
    out, grad = np.empty(fast.N_OUT), np.empty((fast.N_GRAD, 3))
    status = fast.step_one_with_gradient(2.0, 0.9, 0.1, 0.0, 0.0, *P, fast.DEFAULT_DT, out, grad, *fast.sensitivity_work())
    assert status != 0 and np.isnan(grad).all()


@pytest.mark.parametrize("c", [0, 1, 2])
def test_the_check_would_see_a_wrong_gradient(c):
    # a derivative off by 1e-5 relative (what FD with a careless step gives) is caught at 1e-6
    x, u = (3.0, 1.5), np.array([0.25, 500.0, 800.0])
    a, b = _central(x, u, c, (1e-6, 1e-2, 1e-2)[c]), _central(x, u, c, (5e-7, 5e-3, 5e-3)[c])
    fd = (4 * b - a) / 3
    out, grad = np.empty(fast.N_OUT), np.empty((fast.N_GRAD, 3))
    fast.step_one_with_gradient(*x, *u, *P, fast.DEFAULT_DT, out, grad, *fast.sensitivity_work())
    wrong = grad[:, c] * (1 + 1e-5)
    assert np.abs(grad[:, c] - fd).max() <= 1e-6 * np.abs(fd).max() < np.abs(wrong - fd).max()
