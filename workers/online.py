"""The trajectory optimisation solved online, at the measured apex state (the paper's Sec. VII: "too slow
for online optimisation" at 15 s a solve; here a solve takes milliseconds, and the hopper falls for
about 0.2 s between apex and touchdown).

At each apex, Eqs. 5-7 at the measured state towards the step's fixed point, with the main job's
solver (exact gradients), warm-started from the policy's control there, on the nominal model:

1. with the decay target ONLINE_DECAY (V_k+1 <= 0.01 V_k): the paper's own 1 - alpha = 0.1 puts the
   cheapest control exactly on the bound, so a pushed state with V > 1 before the plan's last step
   cannot end inside the goal's V <= 0.1 (a probe: 57.5 % at sigma = 0.5 against the policy's 79.6 %;
   with 0.01, 90.0 %);
2. where that is infeasible, the paper's bound (1 - alpha);
3. where that is infeasible too, the control with the smallest V_k+1 the solver's own search finds
   (`fallback`), never an exception.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov, find_limit_cycle
from workers.model.limit_cycle import NoLimitCycleError

#: The decay the online controller asks for first: V_k+1 <= ONLINE_DECAY * V_k.
ONLINE_DECAY = 0.01


class OnlineOutcome(StrEnum):
    """Which decay an online control met (str-valued: stored and answered as its value)."""

    TIGHT = "tight"
    PAPER = "paper"
    FALLBACK = "fallback"
    FIXED_POINT = "fixed point"

    @property
    def message(self) -> str:
        return OUTCOME_MESSAGES[self]


OUTCOME_MESSAGES = {
    OnlineOutcome.TIGHT: f"V_k+1 <= {ONLINE_DECAY:g} V_k, the online target, met",
    OnlineOutcome.PAPER: f"V_k+1 <= {ONLINE_DECAY:g} V_k infeasible; the paper's bound V_k+1 <= (1 - alpha) V_k met",
    OnlineOutcome.FALLBACK: "neither bound feasible: the control with the smallest V_k+1 the search found",
    OnlineOutcome.FIXED_POINT: "the state is on the fixed point: its cycle's own control",
}


def outcomes_described() -> str:
    """Each outcome's value and message, for the API's descriptions."""
    return "; ".join(f"{o.value}: {o.message}" for o in OnlineOutcome)


@dataclass(frozen=True)
class OnlineControl:
    control: tuple[float, float, float]
    v_now: float
    v_next: float | None  # predicted by the nominal (fast) model; None when the step fails there
    decay_met: bool  # v_next <= (1 - alpha) v_now, the paper's bound (to the solver's feasibility_tol, as it solved)
    target: OnlineOutcome
    solve_ms: float

    @property
    def fallback(self) -> bool:
        return self.target is OnlineOutcome.FALLBACK


class OnlineSolver:
    """solve(x, fixed_point, warm) -> OnlineControl.

    theta* of a fixed point is one of the solver's starts. Finding it exactly (find_limit_cycle) takes
    50-100 ms, once per fixed point, which is most of a step's budget on every new step of a plan: a
    start needs only a close value, and `theta_hint(fixed_point)` (the policy's foot angle at the fixed
    point itself, trained on the centre rows where it is theta*) gives one in microseconds. The exact
    value is found only for a state on the fixed point (whose control it is)."""

    def __init__(self, lyapunov: OrbitalLyapunov | None = None, params: HopperParams | None = None,
                 decay: float = ONLINE_DECAY, theta_hint=None, *, robot=None):
        """robot (workers.model.robot.Robot, default the paper's): the actuator limits the solves keep, and the
        lyapunov function and params where those are not given."""
        from workers.model.robot import PAPER
        from workers.trajopt.problem import Bounds, OptimiseSettings

        robot = PAPER if robot is None else robot
        lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
        params = robot.params if params is None else params
        self.robot = robot
        self.lyapunov = lyapunov
        self.paper = OptimiseSettings(lyapunov=lyapunov, params=params, bounds=Bounds.for_robot(robot))
        self.tight = replace(self.paper, lyapunov=replace(lyapunov, alpha=1.0 - decay))
        self._theta_star: dict[tuple[float, float], float] = {}
        self.theta_hint = theta_hint

    def theta_star(self, fixed_point) -> float:
        key = (float(fixed_point[0]), float(fixed_point[1]))
        if key not in self._theta_star:
            try:
                self._theta_star[key] = find_limit_cycle(*key, self.paper.params).theta
            except NoLimitCycleError:
                self._theta_star[key] = 0.2  # a start only: the solver's other starts do the rest
        return self._theta_star[key]

    def with_params(self, params: HopperParams) -> tuple:
        """(tight, paper) settings on another model of the plant (the adaptive controller's estimate)."""
        if params == self.paper.params:
            return self.tight, self.paper
        return self.tight.on_model(params), self.paper.on_model(params)

    def solve(self, x, fixed_point, warm=None, params: HopperParams | None = None) -> OnlineControl:
        from workers.trajopt.problem import DecayProblem
        from workers.trajopt.search import refine, search_controls
        from workers.trajopt.solver import solve_initial_condition

        t0 = time.perf_counter()
        tight, paper = self.with_params(params) if params is not None else (self.tight, self.paper)
        x, xi = np.asarray(x, float), np.asarray(fixed_point, float)
        v_now = float(self.lyapunov.value(x, xi))
        key = (float(xi[0]), float(xi[1]))
        th = self.theta_star(xi) if v_now == 0.0 or self.theta_hint is None or key in self._theta_star \
            else float(self.theta_hint(key))
        z = None if warm is None else np.asarray(warm, float) / paper.u_scale
        for target, settings, search in ((OnlineOutcome.TIGHT, tight, False), (OnlineOutcome.PAPER, paper, True)):
            r = solve_initial_condition(xi, x, th, settings, warm=z, search=search)
            if r.feasible:
                outcome = OnlineOutcome.FIXED_POINT if r.v_k == 0 else target
                return self._answer((r.theta, r.p_c, r.p_r), x, xi, v_now, outcome, t0, settings.params)
        # nothing meets the paper's bound: the smallest V_k+1 of the solver's search, refined
        problem = DecayProblem(xi, x, paper)
        grid = search_controls(paper.bounds, float(x[1]), paper.params.l0)
        if warm is not None:
            grid = np.vstack([grid, np.asarray(warm, float)[None, :]])
        ok, _, _, v_next = problem.simulate(grid)
        ratio = np.where(ok, v_next / max(problem.v_k, 1e-300), np.inf)
        j = int(np.argmin(ratio))
        step = np.array([0.02, 0.05, 0.05]) * (paper.bounds.hi - paper.bounds.lo)
        u, _ = refine(problem, grid[j], step, paper.bounds) if np.isfinite(ratio[j]) else (grid[j], None)
        return self._answer(tuple(float(v) for v in u), x, xi, v_now, OnlineOutcome.FALLBACK, t0, paper.params)

    def hedge(self, x, fixed_point, u, models) -> tuple[float, float, float]:
        """The control from u that minimises the expected V_k+1 over models = [(weight, HopperParams), ...]
        (the landing averaged over the models' predictions, not predicted on their averaged parameters);
        u itself where that is no better."""
        from scipy.optimize import minimize

        from workers.trajopt.problem import DecayProblem

        x, xi = np.asarray(x, float), np.asarray(fixed_point, float)
        if float(self.lyapunov.value(x, xi)) == 0.0:
            return tuple(u)
        weights = np.array([w for w, _ in models])
        problems = [DecayProblem(xi, x, self.paper.on_model(p)) for _, p in models]
        bound = 1.0 - self.paper.lyapunov.alpha

        def expected_v(z):
            parts = [pb.evaluate(z) for pb in problems]  # c = (1 - alpha) - V_k+1 / V_k
            v = np.array([(bound - c) for _, _, c, _ in parts])
            g = -np.array([cg for _, _, _, cg in parts])
            return float(weights @ v), weights @ g

        scale = self.paper.u_scale
        z0 = np.asarray(u, float) / scale
        # SLSQP (bounds only): 2-9 ms a hedge over three models here, L-BFGS-B 40-190 ms (its setulb, 2 ms a call)
        r = minimize(expected_v, z0, jac=True, method="SLSQP", bounds=self.paper.bounds.scaled(scale),
                     options={"maxiter": 50, "ftol": 1e-12})
        if r.fun < expected_v(z0)[0]:
            return tuple(float(v) for v in self.paper.bounds.clip(r.x * scale))
        return tuple(u)

    def _answer(self, u, x, xi, v_now, target, t0, params: HopperParams | None = None,
                v_next: float | None = None) -> OnlineControl:
        # a solution on the paper's bound meets it to the solver's tolerance, as the table's feasible rows do
        if v_next is None:  # (given: the caller simulated u on the same model already)
            _, v_next, met = predict(x, xi, u, self.lyapunov, params or self.paper.params,
                                     rtol=self.paper.feasibility_tol)
        else:
            met = bool(self.lyapunov.decay_holds(v_next, v_now, rtol=self.paper.feasibility_tol))
        return OnlineControl(control=(float(u[0]), float(u[1]), float(u[2])), v_now=v_now, v_next=v_next,
                             decay_met=met, target=target, solve_ms=(time.perf_counter() - t0) * 1000.0)


def predict(x, fixed_point, u, lyapunov: OrbitalLyapunov = OrbitalLyapunov(), params: HopperParams = DEFAULT_PARAMS,
            *, rtol: float = 0.0) -> tuple[float, float | None, bool]:
    """(V now, V after the step under the nominal fast model or None when it fails, the paper's decay holds
    with a relative slack rtol on its bound)."""
    from workers.model import apex_map

    x, xi = np.asarray(x, float), np.asarray(fixed_point, float)
    v_now = float(lyapunov.value(x, xi))
    b = apex_map(x[None, :], np.asarray(u, float)[None, :], params, parallel=False)
    v_next = float(lyapunov.value(b.next_states, xi)[0]) if b.ok[0] else None
    return v_now, v_next, v_next is not None and bool(lyapunov.decay_holds(v_next, v_now, rtol=rtol))
