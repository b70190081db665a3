"""SLSQP over the fast model: a few starts chosen to work anywhere in the box, then a search.

The starts, in order: the solution of the nearest initial condition already solved in the same
chunk (a warm start: neighbours on a ring have nearly the same optimum), the limit cycle's
control (theta*, 0, 0), a foot angle that can touch down from this apex at all (theta above
acos(y_k / l0): below it the step fails and SLSQP never leaves the penalty plateau), and a few
fixed restarts. After the third start fails, a coarse search over the bounds (workers/trajopt/search.py:
some 5,750 controls, one batched call of the fast model, its best refined) decides whether the rest are worth
trying: with no control of it meeting the decay the row is infeasible there (no row the later starts or the
search solve lacked one, over the whole box). Otherwise the restarts follow, then SLSQP from the search's best
controls; a feasible control of the search is kept even when SLSQP cannot improve it. An infeasible row's
message says what was tried. (The legacy solver tries every start, then the search.)
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from workers.trajopt.neighbours import JUMP, neighbour_order, predicted_start
from workers.trajopt.problem import (
    U_SCALE,
    Bounds,
    DecayProblem,
    OptimiseSettings,
    is_penalty,
)
from workers.trajopt.result import SolveResult, SolveStatus
from workers.trajopt.search import GATE_CONFIRM, GATE_THIN, SEARCH_STARTS, coarse_search, touchdown_angle
from workers.trajopt.slsqp import slsqp_direct, slsqp_minimize

# scipy's SLSQP exit modes that the result distinguishes (scipy/optimize/_slsqp_py.py).
SLSQP_SUCCESS = 0
SLSQP_INCOMPATIBLE_CONSTRAINTS = 4  # "Inequality constraints incompatible"
SLSQP_ITERATION_LIMIT = 9

#: Margin (rad) above the smallest foot angle that touches down from the apex.
TOUCHDOWN_MARGIN = 0.05
#: Starts tried before the search decides whether the rest are worth trying (the neighbour, its solution or
#: theta*, and the next two; rows solved later all had a control of the search meeting the decay).
GATE_AFTER = 3


def starting_points(theta_star: float, x_k, bounds: Bounds, l0: float, warm=None,
                    scale: np.ndarray = U_SCALE, prior=None) -> list[tuple[str, np.ndarray]]:
    """(label, z) starts in scaled units (rad, and the robot's force unit `scale`[1]: kN for the paper), best
    first. The forces of the starts are so many force units (2: a fifth of the paper's bound), the angles are
    relative to the touchdown angle of y_k / l0: both the same numbers for a dynamically similar robot."""
    lo, hi = bounds.lo / scale, bounds.hi / scale
    td = touchdown_angle(float(x_k[1]), l0) + TOUCHDOWN_MARGIN
    t = theta_star
    raw: list[tuple[str, tuple]] = []
    if warm is not None:
        raw.append(("neighbour", tuple(warm)))
    if prior is not None:  # warm was predicted from it: the neighbour's own solution next, today's first start
        raw.append(("neighbour's solution", tuple(prior)))
    raw.append(("theta*", (t, 0.0, 0.0)))
    if t < td:
        raw += [("touchdown", (td, 0.0, 0.0)), ("touchdown+push", (td, 0.0, 2.0)), ("touchdown+brake", (td, 2.0, 0.0))]
    tt = max(t, td)
    raw += [("restart", z) for z in ((tt, 0.0, 2.0), (tt, 2.0, 0.0), (tt, 2.0, 2.0), (tt, 10.0, 10.0),
                                     (max(tt - 0.1, td), 2.0, 2.0), (tt + 0.1, 2.0, 2.0))]
    if bounds.theta[0] < 0:  # the foot behind the mass: the only way to speed up much in one step
        raw.append(("foot behind", (-max(td, 0.1), 0.0, 2.0)))
    out, seen = [], set()
    for label, z in raw:
        zc = np.clip(np.array(z, dtype=float), lo, hi)
        key = tuple(np.round(zc, 12))
        if key not in seen:
            seen.add(key)
            out.append((label, zc))
    return out


def _slsqp(problem: DecayProblem, z0: np.ndarray):
    s = problem.settings
    bounds = s.bounds.scaled(problem.u_scale)
    z0 = np.clip(z0, [b[0] for b in bounds], [b[1] for b in bounds])
    run = slsqp_minimize if s.solver == "legacy" else slsqp_direct  # the same iterates; direct is faster
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return run(problem, z0, bounds, s.maxiter, s.ftol)


def _accept(problem: DecayProblem, u: np.ndarray):
    """(ok, mcot, next state, V_next) when u meets the decay condition (re-simulated), else None."""
    settings = problem.settings
    ok, mcot, nxt, v_next = problem.simulate(u)
    if ok[0] and settings.lyapunov.decay_holds(v_next[0], problem.v_k, rtol=settings.feasibility_tol):
        return ok, mcot, nxt, v_next
    return None


def _gate(problem, settings, x_k, full_search):
    """The gate's search: the thinned grid, and where it finds the row hopeless by less than GATE_CONFIRM times the
    bound, the full search (full_search(): run once, kept for the solve) to decide (the thinned grid alone lost one
    row of the whole box's 270,600)."""
    gate = coarse_search(problem, settings, x_k, GATE_THIN)
    if gate.hopeless and np.min(gate.ratio) <= GATE_CONFIRM * (1.0 - settings.lyapunov.alpha):
        return full_search()
    return gate


def _failed_status(last) -> SolveStatus:
    """A row's status when nothing met the decay, from the last SLSQP run's exit."""
    slsqp_status = last.get("status", SLSQP_SUCCESS)
    if slsqp_status == SLSQP_ITERATION_LIMIT:
        return SolveStatus.ITERATION_LIMIT
    if slsqp_status in (SLSQP_SUCCESS, SLSQP_INCOMPATIBLE_CONSTRAINTS):
        return SolveStatus.INFEASIBLE
    return SolveStatus.FAILED


def solve_initial_condition(x_i, x_k, theta_star: float, settings: OptimiseSettings, *, ic_index: int = 0,
                            level: float | None = None, angle_index: int | None = None,
                            warm: np.ndarray | None = None, search: bool = True,
                            prior: np.ndarray | None = None) -> SolveResult:
    """Solve Eqs. 5-7 for one initial condition; never raises for a failed solve. warm: a scaled
    control to try first (the solution of a neighbouring initial condition). search=False: give up
    after the starts (the online controller's first, tighter attempt: the search costs ~0.25 s). prior: the
    neighbour's own solution when warm is a prediction from it: tried next when warm fails, and also when the
    optimum found from warm lies more than JUMP from warm (another basin, maybe a dearer one): the cheaper stands."""
    t0 = time.perf_counter()
    problem = DecayProblem(x_i, x_k, settings)
    base = dict(ic_index=int(ic_index), level=level, angle_index=angle_index, xdot=float(x_k[0]), y=float(x_k[1]),
                v_k=problem.v_k)

    def result(st: SolveStatus, u, sim, message: str, nit: int, starts: int) -> SolveResult:
        ok, mcot, nxt, v_next = sim
        good = bool(ok[0])
        return SolveResult(**base, theta=float(u[0]), p_c=float(u[1]), p_r=float(u[2]),
                           next_xdot=float(nxt[0, 0]) if good else None, next_y=float(nxt[0, 1]) if good else None,
                           v_next=float(v_next[0]) if good else None, step_mcot=float(mcot[0]) if good else None,
                           feasible=st.success and good, status=st.value, message=message, nit=nit,
                           nfev=problem.nfev, solve_time=time.perf_counter() - t0, starts=starts)

    if problem.v_k == 0.0:
        # Eq. 7 then allows only x_{k+1} = x_i: the limit cycle itself.
        u = np.array([theta_star, 0.0, 0.0])
        return result(SolveStatus.FIXED_POINT, u, problem.simulate(u), SolveStatus.FIXED_POINT.message, 0, 0)
    nit, last, tried = 0, None, []
    scale = problem.u_scale
    lo, hi = settings.bounds.lo / scale, settings.bounds.hi / scale
    # the first start alone (as starting_points has it): the list is built only when it fails, as it mostly does not
    first = ("neighbour", tuple(warm)) if warm is not None else ("theta*", (theta_star, 0.0, 0.0))
    starts = [(first[0], np.clip(np.array(first[1], dtype=float), lo, hi))]
    if settings.solver == "legacy":  # today's cost: every start built at once
        starts = starting_points(theta_star, x_k, settings.bounds, settings.params.l0, warm, scale, prior)

    def attempt(label: str, z0: np.ndarray):
        nonlocal nit, last
        r = _slsqp(problem, z0)
        nit += int(r.get("nit", 0))
        last = r
        tried.append(label)
        f, _, c, _ = problem.evaluate(r.x)
        if c >= -settings.feasibility_tol and not is_penalty(f):
            u = settings.bounds.clip(r.x * scale)
            sim = _accept(problem, u)
            if sim is not None:
                return u, sim
        return None

    searched = None  # the search (workers/trajopt/search.Search), once run

    def run_search():
        nonlocal searched
        if searched is None:
            searched = coarse_search(problem, settings, x_k)
        return searched

    n = 0
    while n < len(starts):
        label, z0 = starts[n]
        n += 1
        found = attempt(label, z0)
        if found:
            st = SolveStatus.SOLVED
            msg = st.message if n == 1 else f"{st.message} (start {n}, {label}, after {', '.join(tried[:-1])})"
            if n == 1 and prior is not None and np.max(np.abs(found[0] / scale - starts[0][1])) > JUMP:
                other = attempt("neighbour's solution", prior)
                if other and other[1][1][0] < found[1][1][0]:
                    return result(st, *other, f"{st.message} (the neighbour's solution: cheaper than the "
                                  "predicted start's optimum)", nit, 2)
            return result(st, *found, msg, nit, n)
        if n == 1 and len(starts) == 1:
            starts = starting_points(theta_star, x_k, settings.bounds, settings.params.l0, warm, scale, prior)
        if search and n == GATE_AFTER and n < len(starts) and settings.solver != "legacy" and \
                (gate := _gate(problem, settings, x_k, run_search)).hopeless:
            # the gate's search, refined, found no control within GATE_RATIO of the decay: the restarts left (and
            # SLSQP from the search's best) are skipped; they solved no such row over the whole box
            # (docs/results/solver.md). (Not hopeless: the restarts, then the full search where they all fail.)
            st = _failed_status(last)
            u = settings.bounds.clip(last.x * scale)
            return result(st, u, problem.simulate(u), f"{st.message}; tried {n} starts "
                          f"({', '.join(dict.fromkeys(tried))}) and {gate.note}: none comes near the decay, so the "
                          f"{len(starts) - n} restarts left were skipped", nit, len(tried))
    if not search:
        u = settings.bounds.clip(last.x * scale)
        return result(SolveStatus.INFEASIBLE, u, problem.simulate(u), f"{SolveStatus.INFEASIBLE.message}; tried "
                      f"{len(starts)} starts, no search", nit, len(tried))
    # Every start failed: the search (run once) over the bounds, refined around its best controls, and SLSQP
    # from them (from the cheapest feasible ones, if any).
    grid, ratio, mcot, feasible_first, search_note, _ = run_search()
    bound = 1.0 - settings.lyapunov.alpha
    candidates = feasible_first if feasible_first is not None else \
        [j for j in np.argsort(ratio)[:SEARCH_STARTS] if np.isfinite(ratio[j])]
    for j in candidates:
        found = attempt("search", grid[j] / scale)
        if found:
            st = SolveStatus.SOLVED
            return result(st, *found, f"{st.message} (from {search_note}, after {len(starts)} starts)", nit,
                          len(tried))
    feasible = [j for j in candidates if ratio[j] <= bound]
    if feasible:  # SLSQP could not improve on it: the search's control stands
        u = grid[min(feasible, key=lambda j: mcot[j] if np.isfinite(mcot[j]) else math.inf)]
        sim = _accept(problem, u)
        if sim is not None:
            st = SolveStatus.SOLVED
            return result(st, u, sim, f"{st.message} (a control of {search_note}; SLSQP did not improve it)",
                          nit, len(tried))
    # Nothing met the decay condition: report the last SLSQP point with the reason.
    st = _failed_status(last)
    u = settings.bounds.clip(last.x * scale)
    labels = ", ".join(dict.fromkeys(tried))
    msg = f"{st.message}; tried {len(starts)} starts ({labels}) and {search_note}; SLSQP: {last.get('message', '-')}"
    return result(st, u, problem.simulate(u), msg, nit, len(tried))


def solve_initial_conditions(x_i, theta_star: float, states: np.ndarray, settings: OptimiseSettings,
                             ic_indices=None, ic_levels=None, angle_indices=None, warm_start: bool = True) -> list[SolveResult]:
    """Solve a chunk of initial conditions of one fixed point (what one Ray task does), each warm
    started from the solution of the nearest one already solved (in the ellipse's own units). The "neighbour"
    solver solves them in neighbour_order (the rows come back in the chunk's order); "legacy" in the chunk's order."""
    n = len(states)
    ic_indices = range(n) if ic_indices is None else ic_indices
    L = settings.lyapunov
    scale = np.array([L.s1, L.s2])
    solved_x, solved_z = [], []
    u_scale = settings.u_scale
    out = [None] * n
    order = range(n) if settings.solver == "legacy" else neighbour_order(states, x_i, scale)
    for j in order:
        lv = None if ic_levels is None or ic_levels[j] is None or np.isnan(ic_levels[j]) else float(ic_levels[j])
        ai = None if angle_indices is None or angle_indices[j] is None or angle_indices[j] < 0 else int(angle_indices[j])
        warm = prior = None
        if warm_start and solved_x:
            sx = np.array(solved_x)
            d = np.sum(((sx - states[j]) / scale) ** 2, axis=1)
            a = int(np.argmin(d if settings.solver == "legacy" else np.round(d, 9)))
            warm = solved_z[a]
            if settings.solver != "legacy" and len(solved_x) >= 3:
                prior = warm
                warm = predicted_start(sx, np.array(solved_z), a, states[j], scale, settings, u_scale)
                prior = None if np.array_equal(warm, prior) else prior
        r = solve_initial_condition(x_i, states[j], theta_star, settings, ic_index=int(ic_indices[j]), level=lv,
                                    angle_index=ai, warm=warm, prior=prior)
        if r.feasible and r.status == SolveStatus.SOLVED.value:
            solved_x.append(states[j])
            solved_z.append(np.array([r.theta, r.p_c, r.p_r]) / u_scale)
        out[j] = r
    return out
