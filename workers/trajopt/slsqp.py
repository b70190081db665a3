"""scipy's SLSQP driven directly: the same C routine, the same iterates, without `minimize`'s wrappers.

From scipy 1.16 SLSQP is a C routine with reverse communication (`scipy.optimize._slsqplib.slsqp`: it returns
asking for f and c, or for their gradients, at its current x). `minimize` drives it through ScalarFunction,
bound and constraint standardisation and per-call array checks, which cost about three times the 3-variable
problem's own evaluations. `slsqp_direct` runs the loop of `scipy.optimize._slsqp_py._minimize_slsqp` on one
DecayProblem: the same state, buffers and calls, so the iterates, nit and status are those of `minimize`
(tests/workers/test_trajopt_solvers.py compares them on rows of the paper grid). Where the routine is missing (older
scipy) or different, it is `minimize`.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult, minimize

try:  # private to scipy; its signature is checked once below
    from scipy.optimize._slsqplib import slsqp as _c_slsqp
except ImportError:  # scipy < 1.16: the Fortran routine, another interface
    _c_slsqp = None

# scipy's exit modes (_slsqp_py.py), for the result's message
EXIT_MODES = {-1: "Gradient evaluation required (g & a)", 0: "Optimization terminated successfully",
              1: "Function evaluation required (f & c)", 2: "More equality constraints than independent variables",
              3: "More than 3*n iterations in LSQ subproblem", 4: "Inequality constraints incompatible",
              5: "Singular matrix E in LSQ subproblem", 6: "Singular matrix C in LSQ subproblem",
              7: "Rank-deficient equality constraint subproblem HFTI",
              8: "Positive directional derivative for linesearch", 9: "Iteration limit reached"}


def slsqp_minimize(problem, z0: np.ndarray, bounds: list[tuple[float, float]], maxiter: int, ftol: float):
    """Today's call: `minimize(method="SLSQP")` on the problem's objective (with its gradient) and its one
    inequality constraint."""
    return minimize(problem.objective, z0, jac=True, method="SLSQP", bounds=bounds,
                    constraints=[{"type": "ineq", "fun": problem.constraint, "jac": problem.constraint_jac}],
                    options={"maxiter": maxiter, "ftol": ftol})


def _direct(problem, z0: np.ndarray, bounds: list[tuple[float, float]], maxiter: int, ftol: float, stop=None,
            max_evals: int | None = None):
    n, m, meq = len(z0), 1, 0
    xl = np.array([b[0] for b in bounds], dtype=float)
    xu = np.array([b[1] for b in bounds], dtype=float)
    x = np.clip(np.asarray(z0, dtype=float).reshape(-1).copy(), xl, xu)
    state = {"acc": ftol, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0, "h3": 0.0, "h4": 0.0,
             "t": 0.0, "t0": 0.0, "tol": 10.0 * ftol, "exact": 0, "inconsistent": 0, "reset": 0, "iter": 0,
             "itermax": int(maxiter), "line": 0, "m": m, "meq": meq, "mode": 0, "n": n}
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    buffer = np.zeros(n * (n + 1) // 2 + 3 * m * n - (m + 5 * n + 7) * meq + 9 * m + 8 * n * n + 35 * n + meq * meq
                      + 28, dtype=np.float64)
    mult = np.zeros(max(1, m + 2 * n + 2), dtype=np.float64)
    C = np.zeros((m, n), dtype=np.float64, order="F")
    d = np.zeros(m, dtype=np.float64)
    # minimize evaluates at x0 clipped to the bounds (x0 is clipped already), then f, c and their gradients
    fx, g, c, cg = problem.evaluate(np.clip(x, xl, xu))
    g = np.array(g, dtype=float)
    C[0, :] = cg
    d[0] = c
    evals = 0
    while True:
        _c_slsqp(state, fx, g, C, d, x, mult, xl, xu, buffer, indices)
        mode = state["mode"]
        if mode == 1:  # f and c at the new x
            evals += 1
            if max_evals is not None and evals > max_evals:  # the caller's bound on the run's cost
                mode = 9  # as scipy's "Iteration limit reached"
                break
            fx, _, c, _ = problem.evaluate(x)
            d[0] = c
        elif mode == -1:  # their gradients, at the iterate the line search accepted
            if stop is not None and stop(x, fx, d[0]):
                mode = 0  # the caller's test says it is good enough: ended as converged
                break
            _, gg, _, cg = problem.evaluate(x)
            g = np.array(gg, dtype=float)
            C[0, :] = cg
        else:
            break
    return OptimizeResult(x=x, fun=fx, jac=g, nit=state["iter"], status=mode, message=EXIT_MODES[mode],
                          success=mode == 0, multipliers=mult[:m])


def slsqp_direct(problem, z0: np.ndarray, bounds: list[tuple[float, float]], maxiter: int, ftol: float, *,
                 stop=None, max_evals: int | None = None):
    """SLSQP on the problem as `slsqp_minimize` runs it (the same iterates), through scipy's C routine directly
    where this scipy has it. stop(z, f, c): asked at each accepted iterate; True ends the run there, as converged
    (the terrain law's early stop); max_evals: evaluations of f and c after which the run ends as out of
    iterations (line searches can spend several an iteration). `minimize`, without the routine, ignores both."""
    if _c_slsqp is None:
        return slsqp_minimize(problem, z0, bounds, maxiter, ftol)
    return _direct(problem, z0, bounds, maxiter, ftol, stop, max_evals)


def slsqp_inside_bound(inside, z0: np.ndarray, margin: float, rtol: float, max_evals: int | None = None):
    """SLSQP on `inside`, a DecayProblem whose decay bound is tightened by `margin` of itself, stopped at the first
    iterate that meets the untightened bound and whose objective moved by at most rtol (relative) since the iterate
    before (and after max_evals evaluations of f and c, as out of iterations). SLSQP comes to an active bound from
    outside it, so on the bound itself it meets it only as it converges; aimed inside, its iterates meet the bound
    sooner. The price: a stop on a plateau SLSQP would later leave."""
    s = inside.settings
    bounds = s.bounds.scaled(inside.u_scale)
    z0 = np.clip(z0, [b[0] for b in bounds], [b[1] for b in bounds])
    # inside's constraint is (1 - alpha') - V'/V; the untightened bound holds where it is >= -margin (1 - alpha)
    c_true = -margin / (1.0 - margin) * (1.0 - s.lyapunov.alpha)
    before: list[float] = []

    def stop(z, f, c) -> bool:
        done = c >= c_true and bool(before) and abs(before[-1] - f) <= rtol * abs(f)
        before.append(float(f))
        return done

    return slsqp_direct(inside, z0, bounds, s.maxiter, s.ftol, stop=stop, max_evals=max_evals)
