"""The paper's trajectory optimisation (Eqs. 5-7) for one initial condition.

    minimise    MCOT(x_k, u)                                    (Eq. 5, 8)
    subject to  x_{k+1} = P(x_k, u)                             (Eq. 6: the apex-to-apex map)
                V(x_{k+1}; x_i) <= (1 - alpha) V(x_k; x_i)      (Eq. 7: the decay of the orbital Lyapunov function)
                u_lo <= u <= u_hi

The decision variable is scaled, z = u / (1 rad, F, F), so that all three are O(1), with F the robot's force
unit 1.25 m g (1 kN for the paper's hopper: workers.model.robot.force_unit), so that a dynamically similar
robot solves the same problem in the same numbers. One
compiled call evaluates the objective, the constraint and both gradients: exact (forward
sensitivities of the fast model, one trajectory) or by forward differences (four trajectories).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from workers.model import apex_map
from workers.model import fast
from workers.model.propagator import params_array
from workers.model.status import StepStatus
# the settings and constants (workers/trajopt/settings.py, loaded without numba), as they were defined here
from workers.trajopt.settings import (GRADIENTS, PENALTY, SOLVERS, U_SCALE, Bounds, OptimiseSettings,  # noqa: F401
                                      is_penalty, u_scale)


@njit(cache=True, error_model="numpy")
def mcot_objective(mcot, ok):
    """Eq. 5: the mechanical cost of transport of the step (PENALTY where it fails)."""
    return mcot if ok else PENALTY


@njit(cache=True, error_model="numpy")
def decay_constraint(v_next, v_k, alpha, ok):
    """Eq. 7 scaled by V_k: (1 - alpha) - V(x_{k+1}) / V(x_k) >= 0 (-PENALTY where the step fails)."""
    return (1.0 - alpha) - v_next / v_k if ok else -PENALTY


@njit(cache=True, error_model="numpy")
def _terms(xk0, xk1, xi0, xi1, th, pc, pr, s1, s2, v_k, alpha, p, dt, out):
    """(objective, constraint, ok, next state) at one control."""
    status = fast.step_one(xk0, xk1, th, pc, pr, p[0], p[1], p[2], p[3], p[4], p[5], dt, out)
    # A step that ends behind its start has no meaningful cost of transport (MCOT < 0).
    ok = status == 0 and out[fast.OUT_DISTANCE] > 0.0
    a = (out[fast.OUT_NEXT_XDOT] - xi0) / s1
    b = (out[fast.OUT_NEXT_Y] - xi1) / s2
    v_next = a * a + b * b
    return mcot_objective(out[fast.OUT_MCOT], ok), decay_constraint(v_next, v_k, alpha, ok), ok, v_next


@njit(cache=True, error_model="numpy")
def evaluate_problem(xk0, xk1, xi0, xi1, z0, z1, z2, s1, s2, v_k, alpha, p, dt, exact, fd_step, res, out, grad,
                     phi_h, gz, f_unit):
    """Objective, constraint and their gradients in the scaled control z, into res:
    [f, df/dz (3), c, dc/dz (3), ok, V_next]. f_unit: the force unit (u_scale[1] = u_scale[2])."""
    u0, u1, u2 = z0, z1 * f_unit, z2 * f_unit  # u_scale
    if exact:
        status = fast.step_one_with_gradient(xk0, xk1, u0, u1, u2, p[0], p[1], p[2], p[3], p[4], p[5], dt, out, grad,
                                             phi_h, gz)
        ok = status == 0 and out[fast.OUT_DISTANCE] > 0.0
        a = (out[fast.OUT_NEXT_XDOT] - xi0) / s1
        b = (out[fast.OUT_NEXT_Y] - xi1) / s2
        v_next = a * a + b * b
        res[0] = mcot_objective(out[fast.OUT_MCOT], ok)
        res[4] = decay_constraint(v_next, v_k, alpha, ok)
        for c in range(3):
            scale = 1.0 if c == 0 else f_unit
            if ok:
                dv = 2.0 * a / s1 * grad[fast.GRAD_NEXT_XDOT, c] + 2.0 * b / s2 * grad[fast.GRAD_NEXT_Y, c]
                res[1 + c] = grad[fast.GRAD_MCOT, c] * scale
                res[5 + c] = -dv / v_k * scale
            else:  # the penalty is flat
                res[1 + c] = 0.0
                res[5 + c] = 0.0
    else:
        f, con, ok, v_next = _terms(xk0, xk1, xi0, xi1, u0, u1, u2, s1, s2, v_k, alpha, p, dt, out)
        res[0] = f
        res[4] = con
        for c in range(3):
            du0 = fd_step if c == 0 else 0.0
            du1 = fd_step * f_unit if c == 1 else 0.0
            du2 = fd_step * f_unit if c == 2 else 0.0
            fh, ch, _, _ = _terms(xk0, xk1, xi0, xi1, u0 + du0, u1 + du1, u2 + du2, s1, s2, v_k, alpha, p, dt, out)
            res[1 + c] = (fh - f) / fd_step
            res[5 + c] = (ch - con) / fd_step
        # leave out[] describing the base point
        _terms(xk0, xk1, xi0, xi1, u0, u1, u2, s1, s2, v_k, alpha, p, dt, out)
    res[8] = 1.0 if ok else 0.0
    res[9] = v_next


class DecayProblem:
    """One initial condition x_k of the fixed point x_i. ``evaluate(z)`` returns
    (objective, its gradient, constraint, its gradient) from one compiled call, and remembers the
    last point so that SLSQP's separate calls for f, f', c, c' cost one."""

    def __init__(self, x_i, x_k, settings: OptimiseSettings):
        self.x_i = np.asarray(x_i, dtype=float)
        self.x_k = np.asarray(x_k, dtype=float)
        self.settings = settings
        self.v_k = float(settings.lyapunov.value(self.x_k, self.x_i))
        self._p = np.array(settings.params.as_tuple())
        self.u_scale = settings.u_scale
        self._f_unit = float(self.u_scale[1])
        self._dt = settings.dt
        self._exact = settings.gradients == "exact"
        self._res = np.empty(10)
        self._out = np.empty(fast.N_OUT)
        self._grad = np.empty((fast.N_GRAD, 3))
        self._phi_h, self._gz = fast.sensitivity_work()
        self._key: bytes | None = None
        self._value = None
        self.nfev = 0  # trajectories simulated

    def evaluate(self, z: np.ndarray):
        key = z.tobytes()
        if key != self._key:
            L = self.settings.lyapunov
            evaluate_problem(self.x_k[0], self.x_k[1], self.x_i[0], self.x_i[1], float(z[0]), float(z[1]), float(z[2]),
                             L.s1, L.s2, self.v_k, L.alpha, self._p, self._dt, self._exact,
                             self.settings.fd_step, self._res, self._out, self._grad, self._phi_h, self._gz,
                             self._f_unit)
            self.nfev += 1 if self._exact else 4
            r = self._res
            self._key, self._value = key, (r[0], r[1:4].copy(), r[4], r[5:8].copy())
        return self._value

    def objective(self, z):
        f, g, _, _ = self.evaluate(z)
        return f, g

    def constraint(self, z):
        return self.evaluate(z)[2]

    def constraint_jac(self, z):
        return self.evaluate(z)[3]

    def simulate(self, u: np.ndarray):
        """(ok, mcot, next states, V_next) for the controls u (rows), one batched call."""
        s = self.settings
        if s.solver == "legacy":  # today's call, its cost kept for the side-by-side bench
            b = apex_map(np.tile(self.x_k, (len(u := np.atleast_2d(u)), 1)), u, s.params, dt=self._dt, parallel=False)
            self.nfev += len(u)
            return b.ok & (b.distance > 0.0), b.mcot, b.next_states, s.lyapunov.value(b.next_states, self.x_i)
        u = np.ascontiguousarray(np.atleast_2d(u), dtype=np.float64)
        if not np.isfinite(u).all():  # as apex_map refuses them
            raise ValueError(f"controls are not all finite: {u}")
        # apex_map's fast path (FastPropagator.batch, serial) without its per-call checks: the same kernel and numbers
        n = len(u)
        out, status = np.empty((n, fast.N_OUT)), np.empty(n, dtype=np.int8)
        fast.step_batch(np.tile(self.x_k, (n, 1)), u, params_array(s.params), self._dt, out, status)
        ok = (status == StepStatus.OK) & (out[:, fast.OUT_DISTANCE] > 0.0)
        next_states = out[:, :2]
        v_next = s.lyapunov.value(next_states, self.x_i)
        self.nfev += n
        return ok, out[:, fast.OUT_MCOT], next_states, v_next
