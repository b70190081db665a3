"""Control laws on a terrain: the control at a measured apex (X, xdot, Y) that steers the hopper towards a gait
(a fixed point (xdot, y) relative to the ground under it) and puts its next foot on ground.

- online-foothold (`FootholdLaw`): the online solve (Eqs. 5-7 at the measured state, workers/online.py) over the
  admissible touchdown angles (workers/footholds.py: the next foothold on ground, `margin` from every edge, the
  descent not tripping), one interval at a time, each at its own relative apex height Y - h; and a one-step
  preview (the receding-horizon idea of Zamani and Bhounsule, DSCC 2020) where the chosen step would leave no
  admissible foothold for the step after it: among candidate controls over the admissible angles, the one with
  the smallest V at the next apex whose next state has admissible footholds.
- nmpc (workers/nmpc.py): the two-step nonlinear MPC baseline, a TerrainLaw too.

Both predict with the fast model of the law's params on the terrain (workers/model/terrain_step.py);
workers/terrain_laws.py names them (TERRAIN_LAWS) and builds one for a terrain (make_terrain_law)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from workers.control_laws import ControlLaw, online_solver, policy_control
from workers.foothold_preview import PREVIEW_WIDTH, PreviewGrid, preview_candidates
from workers.footholds import IV_HEIGHT, IV_HI, IV_LO, MARGIN_L0, Footholds, total_width
from workers.law_warm_up import prepare_fixed_points, warm_up
from workers.model import HopperParams, OrbitalLyapunov, make_propagator
from workers.model.limit_cycle import NoLimitCycleError, fast_cycle_theta
from workers.model.robot import PAPER, Robot
from workers.model.terrain import Terrain
from workers.model.terrain_step import TerrainPropagator
from workers.online import OnlineControl, OnlineOutcome

#: V at or below which the hopper is on its gait: the cycle's passive control, unless its foothold is not admissible.
V_SETTLED = 1e-3
#: Admissible intervals the law solves over before it settles for the best answer so far.
MAX_SOLVES = 3
#: SLSQP runs a decision may make before the preview decides (a decision's time is bounded by them).
MAX_SLSQP = 8
#: SLSQP's iterations, and evaluations of f and c (its line searches took some 3 an iteration in the slowest
#: decisions), per start of a solve over an interval (an infeasible one would spend the solver's 200).
CONSTRAINED_MAXITER = 20
CONSTRAINED_MAX_EVALS = 30
#: Solves aim this share inside the decay bound, stop once it holds and the MCOT settles (docs/results/terrain.md).
DECAY_MARGIN = 0.05
STOP_RTOL = 1e-4
class FootholdMode:
    """How the foothold-aware law chose (str values, recorded per step)."""

    SOLVED = "solved"  # the online solve over an admissible interval, its next state feasible
    PREVIEW = "preview"  # the one-step preview's candidate
    NO_FOOTHOLD = "no foothold"  # no admissible angle at all: the passive control at the hint, no solve


@dataclass(frozen=True)
class FootholdControl:
    control: tuple[float, float, float]
    mode: str
    online: OnlineControl | None  # the solve the control came from (None for a preview candidate)
    foothold_height: float  # h of the segment the control lands on (nominal model); NaN without a foothold
    next_width: float  # the admissible angles (rad) at the predicted next apex
    solves: int
    solve_ms: float


class TerrainLaw(ControlLaw):
    """A law that sees the terrain: control_at(state (X, xdot, Y), fixed_point, *, next_fixed_point=None) -> u,
    next_fixed_point the one the step after aims at (a plan's next step's, the goal's after its last; None: the
    same, as when holding a gait or without a plan): nmpc aims its second step at it, online-foothold ignores it.
    Its model: the fast path of its params on the terrain; footholds keep `margin` (m, default MARGIN_L0 x l0)."""

    terrain_aware: ClassVar[bool] = True
    solves = True

    def __init__(self, terrain: Terrain, policy=None, lyapunov: OrbitalLyapunov | None = None,
                 params: HopperParams | None = None, *, robot: Robot = PAPER, margin: float | None = None):
        super().__init__(policy, lyapunov, params, robot=robot)
        self.terrain = terrain
        self.margin = MARGIN_L0 * robot.params.l0 if margin is None else float(margin)
        self.footholds = Footholds(terrain, self.margin, tuple(robot.theta), self.params)
        self.model = TerrainPropagator(make_propagator("fast", self.params, dt=robot.dt), terrain)
        self.bounds_hi = np.array([robot.p_c_max, robot.p_r_max])

    def control(self, x, fixed_point):
        raise TypeError(f"{self.name} needs the apex (X, xdot, Y) on its terrain: call control_at")

    def prepare(self, fixed_points) -> None:
        """Before a trial: the cycles of the fixed points it will aim at (law_warm_up.prepare_fixed_points)."""
        prepare_fixed_points(self, fixed_points)

    def relative(self, state, h: float) -> tuple[float, float]:
        return (float(state[1]), float(state[2]) - h)

    def valid_next(self, states: np.ndarray, heights: np.ndarray) -> np.ndarray:
        """Whether each next apex, relative to the foothold it came from (height), lies in the robot's box above
        l0: the valid states an execution keeps (NaN rows: not)."""
        with np.errstate(invalid="ignore"):
            xdot, y = states[:, 1], states[:, 2] - heights
            (x_lo, x_hi), (y_lo, y_hi) = self.robot.xdot_range, self.robot.y_range
            return (xdot >= x_lo) & (xdot <= x_hi) & (y >= y_lo) & (y <= y_hi) & (y > self.params.l0)

    def next_width(self, states: np.ndarray) -> np.ndarray:
        """The admissible angles' measure (rad) at each state (NaN rows: 0)."""
        ok = np.isfinite(states).all(axis=1)
        w = np.zeros(len(states))
        if len(states) == 1:  # a decision's own next apex: the one-state search, without the batch's set-up
            w[0] = total_width(self.footholds.intervals(states[0])) if ok[0] else 0.0
        elif ok.any():
            res, counts = self.footholds.intervals_batch(states[ok])
            w[ok] = [total_width(res[r, :counts[r]]) for r in range(len(counts))]
        return w


class FootholdLaw(TerrainLaw):
    name = "online-foothold"

    def __init__(self, terrain: Terrain, policy=None, lyapunov=None, params=None, *, robot: Robot = PAPER,
                 margin: float | None = None):
        super().__init__(terrain, policy, lyapunov, params, robot=robot, margin=margin)
        self.solver = online_solver(policy, self.lyapunov, self.params, robot=robot)
        self.last: FootholdControl | None = None
        self._previous: tuple[float, float, float] | None = None  # the last control applied in the trial
        self._runs_left = MAX_SLSQP
        warm_up(FootholdLaw)

    def start_trial(self) -> None:
        self._previous = None

    def prepare(self, fixed_points) -> None:
        """TerrainLaw.prepare's cycles, and the solver's hint of theta* at each fixed point (kept for the process)."""
        super().prepare(fixed_points)
        for fp in fixed_points:
            self._star(fp)

    def _warm(self, x, fixed_point):
        """The policy's control at x; without a policy the last control applied (a steady gait's next is alike)."""
        if self.policy is not None:
            return policy_control(self.policy, fixed_point, x)
        return self._previous

    def _star(self, fixed_point) -> float:
        """The solver's hint of theta* (a start; kept per fixed point for the process, control_laws.bracketed_theta)."""
        hint = self.solver.theta_hint
        return float(hint((float(fixed_point[0]), float(fixed_point[1])))) if hint is not None else 0.2

    def cycle_theta(self, fixed_point) -> float:
        """theta* of the fixed point's cycle on the law's model (the fast path it predicts with; a few ms once per
        fixed point and process, where the reference root took 50-100 ms inside a decision); the hint without one."""
        try:
            return fast_cycle_theta(float(fixed_point[0]), float(fixed_point[1]), self.params)
        except NoLimitCycleError:
            return self._star(fixed_point)

    def _settled(self, x, fixed_point) -> OnlineControl | None:
        """On the gait already (V <= V_SETTLED): its cycle's own control (theta*, 0, 0), no solve. The decay
        problem at a V of 1e-20 is all rounding, and its solves take the longest (every start, then the search)."""
        t0 = time.perf_counter()
        v = float(self.lyapunov.value(np.asarray(x, float), np.asarray(fixed_point, float)))
        if v > V_SETTLED:
            return None
        u = (self.cycle_theta(fixed_point), 0.0, 0.0)
        return self.solver._answer(u, np.asarray(x, float), np.asarray(fixed_point, float), v,
                                   OnlineOutcome.FIXED_POINT, t0)

    def _reference_height(self, state, iv, theta: float) -> float:
        """h of the interval holding theta (or the nearest one): the relative apex height to solve at first."""
        dist = np.maximum(iv[:, IV_LO] - theta, 0.0) + np.maximum(theta - iv[:, IV_HI], 0.0)
        return float(iv[int(np.argmin(dist)), IV_HEIGHT])

    def constrained(self, state, fixed_point, iv, plan) -> OnlineControl | None:
        """Eqs. 5-7 with theta inside the interval row iv (lo, hi, segment, h), at the apex height relative to h:
        for each (target decay, starts) of plan in turn (the tight, then the paper's), SLSQP from each start
        (None skipped) moved into the interval (not the flat solver's starts and search: the preview stands in
        for them); the first answer that meets its decay, None when none does within the decision's runs."""
        from workers.trajopt.problem import DecayProblem
        from workers.trajopt.slsqp import slsqp_inside_bound
        from workers.trajopt.solver import _accept

        t0 = time.perf_counter()
        x = np.array(self.relative(state, float(iv[IV_HEIGHT])))
        xi = np.asarray(fixed_point, float)
        lo, hi = float(iv[IV_LO]), float(iv[IV_HI])
        v_now = float(self.lyapunov.value(x, xi))
        for target, starts in plan:
            starts = [(min(max(u[0], lo), hi), u[1], u[2]) for u in starts if u is not None]
            base = self.solver.tight if target is OnlineOutcome.TIGHT else self.solver.paper
            settings = replace(base, bounds=replace(base.bounds, theta=(lo, hi)), maxiter=CONSTRAINED_MAXITER)
            problem = DecayProblem(xi, x, settings)
            if problem.v_k == 0.0:
                return None  # on the fixed point: its own control is the unconstrained solve's
            inside = DecayProblem(xi, x, replace(settings, lyapunov=settings.lyapunov.tightened(DECAY_MARGIN)))
            for u0 in starts:
                if self._runs_left <= 0:
                    return None
                self._runs_left -= 1
                res = slsqp_inside_bound(inside, np.asarray(u0) / settings.u_scale, DECAY_MARGIN, STOP_RTOL,
                                         CONSTRAINED_MAX_EVALS)
                u = settings.bounds.clip(res.x * settings.u_scale)
                met = _accept(problem, u)  # re-simulated: (ok, MCOT, next state, V_next) when the decay holds
                # Eq. 7 to the feasibility tolerance too, from the same step (its V_next is the answer's)
                if met is not None and (1.0 - settings.lyapunov.alpha) - met[3][0] / problem.v_k >= \
                        -settings.feasibility_tol:
                    return self.solver._answer(tuple(u), x, xi, v_now, target, t0, settings.params, float(met[3][0]))
        return None

    def _plan(self, grid: PreviewGrid, state, fixed_point, row, j: int, warm, star) -> list:
        """The solves over interval j the grid's candidates there call for: [(target, starts)], the tight decay
        from the cheapest candidate meeting it, the paper's from the cheapest meeting it (or the best one), then
        from the warm control and theta*; [] when no candidate there lowers V."""
        tight, paper = 1.0 - self.solver.tight.lyapunov.alpha, 1.0 - self.solver.paper.lyapunov.alpha
        v_now = float(self.lyapunov.value(np.array(self.relative(state, float(row[IV_HEIGHT]))),
                                          np.asarray(fixed_point, float)))
        met = dict(grid.screen(j, v_now, (tight, paper), self.solver.paper.feasibility_tol))
        plan = [(OnlineOutcome.TIGHT, [met[tight]])] if tight in met else []
        if paper in met or tight in met:
            plan.append((OnlineOutcome.PAPER, [met.get(paper, met.get(tight)), warm, (star, 0.0, 0.0)]))
        return plan

    def control_at(self, state, fixed_point, *, next_fixed_point=None) -> tuple[float, float, float]:
        t0 = time.perf_counter()  # next_fixed_point ignored: its preview is of one step, towards fixed_point
        state = tuple(float(v) for v in state)
        self._runs_left = MAX_SLSQP
        iv = self.footholds.intervals(state)
        star = self._star(fixed_point)
        if not len(iv):  # nowhere to land: every control fails; the cycle's passive one, without a solve
            return self._done((star, 0.0, 0.0), FootholdMode.NO_FOOTHOLD, None, math.nan, 0.0, 0, t0)
        # 1. Eqs. 5-7 over every angle at the height of the ground the reference angle lands on: usually admissible
        previous = self._previous
        ref = previous[0] if previous is not None else star
        h0 = self._reference_height(state, iv, ref)
        x0 = self.relative(state, h0)
        tried: list[tuple[OnlineControl, float]] = []
        r = self._settled(x0, fixed_point)
        warm = self._warm(x0, fixed_point)
        grid = None
        if r is None:  # the robot's whole range of angles, from the warm control, from theta* and the middle
            lo, hi = self.robot.theta
            forces = (0.0, 0.0) if warm is None else (warm[1], warm[2])
            starts = [warm, (star, 0.0, 0.0), (0.5 * (lo + hi), *forces)]
            r = self.constrained(state, fixed_point, (lo, hi, -1, h0),
                                 [(OnlineOutcome.TIGHT, starts), (OnlineOutcome.PAPER, starts)])
        seg = -1 if r is None else self.footholds.admissible(state, r.control[0])
        if seg >= 0 and self.terrain.heights[seg] == h0:
            tried.append((r, h0))
        else:
            # 2. over the admissible intervals nearest its angle, each at its own relative height, from the
            # cheapest candidate of the preview's grid there that meets the decay (none: that interval is not solved)
            th = ref if r is None else r.control[0]
            if r is not None:
                warm = r.control
            grid = self._grid(state, fixed_point, iv)
            dist = np.maximum(iv[:, IV_LO] - th, 0.0) + np.maximum(th - iv[:, IV_HI], 0.0)
            for j in np.argsort(dist, kind="stable")[:MAX_SOLVES]:
                plan = self._plan(grid, state, fixed_point, iv[j], int(j), warm, star)
                c = self.constrained(state, fixed_point, iv[j], plan) if plan else None
                if c is not None and self.footholds.admissible(state, c.control[0]) >= 0:
                    tried.append((c, float(iv[j, IV_HEIGHT])))
                    if c.target is OnlineOutcome.TIGHT:
                        break
        if tried:
            r, h = min(tried, key=lambda t: (t[0].target is OnlineOutcome.FALLBACK, t[0].target is OnlineOutcome.PAPER,
                                             math.inf if t[0].v_next is None else t[0].v_next))
            nxt = self.model.propagate(state, r.control).next_state
            nxt = np.array([nxt if nxt is not None else (math.nan,) * 3])
            width = self.next_width(nxt)[0]
            if width >= PREVIEW_WIDTH and self.valid_next(nxt, np.array([h]))[0]:
                return self._done(r.control, FootholdMode.SOLVED, r, h, width, len(tried), t0)
        return self._preview(state, fixed_point, iv, [c.control for c, _ in tried], t0, 1 + len(tried), grid)

    def _grid(self, state, fixed_point, iv) -> PreviewGrid:
        return PreviewGrid.of(self, state, fixed_point, *preview_candidates(iv, self.bounds_hi))

    def _preview(self, state, fixed_point, iv, solved, t0, solves, grid=None) -> tuple[float, float, float]:
        """Among the solves' answers and the grid's candidates, the one PreviewGrid.choose picks."""
        grid = (self._grid(state, fixed_point, iv) if grid is None else grid).extended(self, state, fixed_point, solved)
        j, width = grid.choose(self)
        u = tuple(float(c) for c in grid.cand[j])
        return self._done(u, FootholdMode.PREVIEW, None, float(grid.heights[j]), width, solves, t0)

    def _done(self, u, mode, online, h, width, solves, t0):
        self._previous = tuple(float(c) for c in u)
        self.last = FootholdControl(tuple(float(c) for c in u), mode, online, h, width, solves,
                                    (time.perf_counter() - t0) * 1000.0)
        return self.last.control

    def step_record(self):
        if self.last is None:
            return {}
        o = self.last.online
        return {"fallback": None if o is None else o.fallback, "online_target": None if o is None else o.target,
                "law_mode": self.last.mode}
