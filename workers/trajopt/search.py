"""The solver's coarse search over the bounds, for an initial condition no start solved: every control of a grid
(foot angles evenly over the bounds and just past the touchdown angle, times actuator forces as shares of their
range) in one batched call of the fast model, the best refined on a local grid (workers/trajopt/solver.py)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from workers.trajopt.problem import Bounds, DecayProblem, OptimiseSettings

#: The coarse search: foot angles evenly over the bounds, and more just past the touchdown angle
#: (from an apex below l0 the best steps touch down at once: measured 2e-3 rad past it), times
#: actuator forces as shares of their range (denser near 0).
SEARCH_ANGLES = 41
TOUCHDOWN_OFFSETS = (5e-4, 1e-3, 2e-3, 4e-3, 7e-3, 0.01, 0.015, 0.02, 0.03, 0.045, 0.06, 0.08, 0.1, 0.13, 0.17)
FORCE_FRACTIONS = (0.0, 0.01, 0.03, 0.06, 0.1, 0.2, 0.35, 0.6, 1.0)
#: The gate's search (whether the restarts left are worth trying) over every GATE_THIN-th angle, offset and force
#: share of the full grid: a subset of it, a sixth of its controls. Over the whole box the search was half the
#: solver's time, nearly all of it at the gate on rows that then proved infeasible; the full grid still runs where
#: every start failed (its controls are SLSQP's last starts), so a row the restarts or the search solve is solved
#: as before.
GATE_THIN = 2
#: Where the thinned grid finds a row hopeless by less than this many times the bound, the full grid decides.
GATE_CONFIRM = 3.0
#: Candidates of the search that are refined (a local grid, halved REFINE_ROUNDS times) and started from.
SEARCH_STARTS = 3
REFINE_ROUNDS = 5
#: The solver skips the restarts left only where the search's best V_k+1/V_k exceeds this many times the bound
#: (at 1.0 a new user's trial lost two rows, ratios 1.07 and 1.12, that the 4th and 9th starts solved).
GATE_RATIO = 1.5


def touchdown_angle(y_k: float, l0: float) -> float:
    """The smallest |theta| for which the foot reaches the ground from apex height y_k: touchdown
    is at l0 cos(theta), so |theta| must exceed acos(y_k / l0) (0 when y_k >= l0)."""
    return math.acos(min(y_k / l0, 1.0))


def search_controls(bounds: Bounds, y_k: float, l0: float, thin: int = 1) -> np.ndarray:
    """The coarse search's controls (N, 3) in physical units, inside the bounds (thin: every thin-th angle, offset
    and force share of the grid)."""
    td = touchdown_angle(y_k, l0)
    offsets, forces = TOUCHDOWN_OFFSETS[::thin], np.array(FORCE_FRACTIONS[::thin])
    th = list(np.linspace(bounds.theta[0], bounds.theta[1], SEARCH_ANGLES)[::thin])
    th += [td + d for d in offsets] + [-(td + d) for d in offsets]
    th = np.unique(np.clip(th, *bounds.theta))
    fc = bounds.p_c[0] + forces * (bounds.p_c[1] - bounds.p_c[0])
    fr = bounds.p_r[0] + forces * (bounds.p_r[1] - bounds.p_r[0])
    return np.array(np.meshgrid(th, fc, fr, indexing="ij")).reshape(3, -1).T


def refine(problem: DecayProblem, u: np.ndarray, step: np.ndarray, bounds: Bounds) -> tuple[np.ndarray, float]:
    """A local grid search around u: 5 x 5 x 5 controls spaced `step`, recentred on the best and
    halved REFINE_ROUNDS times. Returns the control with the smallest V_k+1 / V_k and that ratio."""
    offsets = np.array(np.meshgrid(*[np.linspace(-1, 1, 5)] * 3, indexing="ij")).reshape(3, -1).T
    best_u, best_r = u, math.inf
    for _ in range(REFINE_ROUNDS):
        cand = bounds.clip(best_u + offsets * step)
        ok, _, _, v_next = problem.simulate(cand)
        # (V_k = 0: the online fallback on a fixed point whose passive step failed; the smallest V_k+1 then)
        r = np.where(ok, v_next / (problem.v_k if problem.v_k > 0 else 1.0), np.inf)
        j = int(np.argmin(r))
        if r[j] <= best_r:
            best_u, best_r = cand[j], float(r[j])
        step = step / 2
    return best_u, best_r


class Search(NamedTuple):
    grid: np.ndarray  # the controls (N, 3), the refined ones in place
    ratio: np.ndarray  # V_k+1 / V_k per control (inf where the step fails)
    mcot: np.ndarray
    feasible: list | None  # the controls meeting the decay to start SLSQP from, cheapest first; None: none does
    note: str  # for messages
    hopeless: bool  # even the best is beyond GATE_RATIO times the bound: the restarts left are not worth trying


def coarse_search(problem: DecayProblem, settings: OptimiseSettings, x_k, thin: int = 1) -> Search:
    """The coarse search over the bounds (one batched call of the fast model), the best controls refined when none
    meets the decay (thin: search_controls'; GATE_THIN for the gate's)."""
    grid = search_controls(settings.bounds, float(x_k[1]), settings.params.l0, thin)
    ok, mcot, _, v_next = problem.simulate(grid)
    ratio = np.where(ok, v_next / problem.v_k, np.inf)
    bound = 1.0 - settings.lyapunov.alpha
    feasible = np.flatnonzero(ratio <= bound)
    candidates = list(feasible[np.argsort(mcot[feasible])][:SEARCH_STARTS])
    if not candidates:  # none feasible: refine the most promising ones
        step = np.array([0.02, 0.05, 0.05]) * (settings.bounds.hi - settings.bounds.lo)
        for j in np.argsort(ratio)[:SEARCH_STARTS]:
            if np.isfinite(ratio[j]):
                grid[j], ratio[j] = refine(problem, grid[j], step, settings.bounds)
        candidates = [j for j in np.argsort(ratio)[:SEARCH_STARTS] if ratio[j] <= bound]
    best_ratio = float(np.min(ratio)) if len(ratio) else math.inf
    note = (f"a search over {len(grid)} controls, refined around the best (best V_k+1/V_k {best_ratio:.3g}, "
            f"{int(np.sum(ratio <= bound))} feasible)")
    return Search(grid, ratio, mcot, candidates or None, note,
                  hopeless=not candidates and not best_ratio <= GATE_RATIO * bound)
