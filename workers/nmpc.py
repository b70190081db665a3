"""The two-step nonlinear MPC baseline on a terrain (Rutschmann, Satzinger, Byl and Byl, "Nonlinear model
predictive control for rough-terrain robot hopping": two steps of horizon were enough on rough terrain).

At each apex (X, xdot, Y), over the pair of controls (u_1, u_2):

    minimise  V(x_2; xi_2) + STAGE_WEIGHT V(x_1; xi_1)    x_j the j-th apex relative to its foothold's h
    subject to  both footholds admissible (workers/footholds.py: on ground, a margin from every edge),
                x_1 in the robot's box above l0 (the valid states)

xi_1 the step's fixed point, xi_2 the next step's (`next_fixed_point`: a plan's next step's; xi_1 itself without
one, as when holding a gait or not following a plan), on the fast model of the law's params on the terrain, within
a time budget per decision: random shooting (u_1 over the admissible angles here, u_2 over the admissible angles at
each u_1's next apex, forces drawn over their bounds, denser near 0), then local refinement of the best pair
(Gaussian moves, shrinking) until the budget is spent, the pairs `_seeds` weighs (the last decision's planned second
control, the cycle's passive control) beside the first round's. At least one round runs whatever the budget. u_1 is
applied; the search restarts at the next apex (its random stream seeded once per trial: the same trial draws the
same candidates, though how many fit in the budget depends on the machine). When no pair lands twice: the first
step with the least stage cost among those staying valid, else the least V among those landing with xdot > 0, else
the cycle's passive control at the nearest admissible angle; never an arbitrary candidate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from workers.footholds import IV_HI, IV_LO
from workers.law_warm_up import warm_up
from workers.model import HopperParams, OrbitalLyapunov
from workers.model.limit_cycle import NoLimitCycleError, fast_cycle_theta
from workers.model.robot import PAPER, Robot
from workers.model.terrain import Terrain
from workers.terrain_control import FootholdLaw, FootholdMode, TerrainLaw

#: The budget per decision (ms) when none is given: the foothold-aware law's median target.
DEFAULT_BUDGET_MS = 2.0
#: The weight of the first apex's V beside the second's (a stage cost: without it the first apex goes anywhere).
STAGE_WEIGHT = 0.1
#: Random shooting: first controls, and second controls per first.
FIRST = 24
SECOND = 6
#: Local refinement: pairs per round, the first round's spread (rad; share of the force bounds), its shrinking.
REFINE = 32
SPREAD = (0.05, 0.05)
SHRINK = 0.7


@dataclass(frozen=True)
class NmpcControl:
    control: tuple[float, float, float]
    second: tuple[float, float, float] | None  # the planned second control (None when nothing landed)
    v2: float  # the predicted V at the second apex (inf when no pair landed twice)
    rounds: int
    evaluated: int  # pairs simulated
    solve_ms: float


def sample_angles(rng: np.random.Generator, iv: np.ndarray, n: int) -> np.ndarray:
    """n angles uniform over the union of the interval rows (by width)."""
    w = iv[:, IV_HI] - iv[:, IV_LO]
    p = w / w.sum() if w.sum() > 0 else np.full(len(w), 1.0 / len(w))
    j = rng.choice(len(iv), size=n, p=p)
    return iv[j, IV_LO] + rng.random(n) * w[j]


class NmpcLaw(TerrainLaw):
    name = "nmpc"

    def __init__(self, terrain: Terrain, policy=None, lyapunov: OrbitalLyapunov | None = None,
                 params: HopperParams | None = None, *, robot: Robot = PAPER, margin: float | None = None,
                 budget_ms: float = DEFAULT_BUDGET_MS, seed: int = 0):
        super().__init__(terrain, policy, lyapunov, params, robot=robot, margin=margin)
        self.budget_ms = float(budget_ms)
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.last: NmpcControl | None = None
        warm_up(FootholdLaw)  # the kernels its decisions share with online-foothold's, loaded before the first is timed

    def start_trial(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.last = None

    def forces(self, n: int) -> np.ndarray:
        """(n, 2) forces over the bounds, denser near 0 (a quarter exactly 0)."""
        f = self.rng.random((n, 2)) ** 3 * self.bounds_hi
        f[self.rng.random((n, 2)) < 0.25] = 0.0
        return f

    def _first_apex(self, s1: np.ndarray, h1: np.ndarray, fixed_point) -> np.ndarray:
        """STAGE_WEIGHT V at the first apex relative to its foothold (towards xi_1); inf outside the valid states."""
        rel = np.c_[s1[:, 1], s1[:, 2] - h1]
        (x_lo, x_hi), (y_lo, y_hi) = self.robot.xdot_range, self.robot.y_range
        valid = (rel[:, 0] >= x_lo) & (rel[:, 0] <= x_hi) & (rel[:, 1] >= y_lo) & (rel[:, 1] <= y_hi) & \
            (rel[:, 1] > self.params.l0)
        return np.where(valid, STAGE_WEIGHT * self.lyapunov.value(rel, np.asarray(fixed_point, float)), np.inf)

    def _second_apex(self, s1: np.ndarray, u2: np.ndarray, fixed_point) -> np.ndarray:
        """V at the second apex, relative to its foothold, for first next states s1 and second controls u2
        (rows paired); inf where the second step fails or its foothold is not admissible."""
        b = self.model.batch(s1, u2, parallel=False)
        v = np.full(len(u2), np.inf)
        # the admissible predicate row by row (a refined angle may have left its interval)
        ok = np.array([r for r in np.flatnonzero(b.ok) if self.footholds.admissible(s1[r], u2[r, 0]) >= 0],
                      dtype=np.int64)
        if ok.size:
            rel = np.c_[b.next_states[ok, 1], b.next_states[ok, 2] - b.descent.height[ok]]
            v[ok] = self.lyapunov.value(rel, np.asarray(fixed_point, float))
        return v

    def _forward_step(self, u1, s1, h1, fixed_point) -> None:
        """Of first steps that land, none staying valid: the one with the least V at its apex among those moving
        forward (xdot > 0), kept over the rounds. What a decision applies when no pair lands twice and no first step
        stays valid; it applied the round's first candidate whatever it did, and sent the hopper backwards."""
        rel = np.c_[s1[:, 1], s1[:, 2] - h1]
        v = np.where(rel[:, 0] > 0, self.lyapunov.value(rel, np.asarray(fixed_point, float)), np.inf)
        j = int(np.argmin(v))
        if math.isfinite(v[j]) and (self._forward is None or v[j] < self._forward[0]):
            self._forward = (float(v[j]), u1[j])

    def _nothing_landed(self, iv, fixed_point) -> np.ndarray:
        """No first step landed forward: the cycle's passive control, its angle moved into the nearest admissible
        interval."""
        try:
            theta = float(self._passive(fixed_point)[0])
        except NoLimitCycleError:
            theta = 0.2
        near = np.clip(theta, iv[:, IV_LO], iv[:, IV_HI])
        return np.array([float(near[int(np.argmin(np.abs(near - theta)))]), 0.0, 0.0])

    def _cost(self, s1, h1, u2, fps) -> np.ndarray:
        """A pair's cost: V at the second apex towards xi_2 plus the stage cost at the first towards xi_1."""
        return self._second_apex(s1, u2, fps[1]) + self._first_apex(s1, h1, fps[0])

    def _shoot(self, state, iv, fps):
        """One round of random shooting: (u1 (n, 3), u2 (n, 3), V2 (n,)) of the pairs tried."""
        u1 = np.c_[sample_angles(self.rng, iv, FIRST), self.forces(FIRST)]
        b1 = self.model.batch(np.tile(state, (FIRST, 1)), u1, parallel=False)
        ok = np.flatnonzero(b1.ok)
        if not ok.size:
            return u1, np.zeros((FIRST, 3)), np.full(FIRST, np.inf)
        # a first step that lands and stays valid, should no pair land twice
        first = self._first_apex(b1.next_states[ok], b1.descent.height[ok], fps[0])
        if np.isfinite(first).any() and self._fallback is None:
            self._fallback = u1[ok[int(np.argmin(first))]]
        elif self._fallback is None:
            self._forward_step(u1[ok], b1.next_states[ok], b1.descent.height[ok], fps[0])
        res, counts = self.footholds.intervals_batch(b1.next_states[ok])
        pairs1, pairs2, s1 = [], [], []
        for r, i in enumerate(ok):
            if counts[r] == 0:
                continue
            th = sample_angles(self.rng, res[r, :counts[r]], SECOND)
            pairs1.append(np.tile(u1[i], (SECOND, 1)))
            pairs2.append(np.c_[th, self.forces(SECOND)])
            s1.append(np.tile(b1.next_states[i], (SECOND, 1)))
        if not pairs1:
            return u1, np.zeros((FIRST, 3)), np.full(FIRST, np.inf)
        p1, p2, s = np.vstack(pairs1), np.vstack(pairs2), np.vstack(s1)
        h1 = np.repeat(b1.descent.height[[i for r, i in enumerate(ok) if counts[r] > 0]], SECOND)
        return p1, p2, self._cost(s, h1, p2, fps)

    def _pairs(self, state, u1, u2, fps) -> np.ndarray:
        """The cost of each pair (u1[r], u2[r]) from state; inf where a foothold is not admissible or a step fails."""
        b1 = self.model.batch(np.tile(state, (len(u1), 1)), u1, parallel=False)
        v = np.full(len(u1), np.inf)
        ok = np.array([bool(b1.ok[r]) and self.footholds.admissible(state, u1[r, 0]) >= 0 for r in range(len(u1))])
        if ok.any():
            s1 = b1.next_states[ok]
            v[ok] = self._cost(s1, b1.descent.height[ok], u2[ok], fps)
        return v

    def _refine(self, state, best1, best2, spread, fps):
        """REFINE pairs moved about the best pair (angles by spread[0] rad, forces by spread[1] of the bounds)."""
        lo, hi = np.array([self.robot.theta[0], 0.0, 0.0]), np.array([self.robot.theta[1], *self.bounds_hi])
        scale = np.array([spread[0], spread[1] * self.bounds_hi[0], spread[1] * self.bounds_hi[1]])
        u1 = np.clip(best1 + self.rng.standard_normal((REFINE, 3)) * scale, lo, hi)
        u2 = np.clip(best2 + self.rng.standard_normal((REFINE, 3)) * scale, lo, hi)
        return u1, u2, self._pairs(state, u1, u2, fps)

    def _passive(self, fixed_point) -> np.ndarray:
        return np.array([fast_cycle_theta(float(fixed_point[0]), float(fixed_point[1]), self.params), 0.0, 0.0])

    def _seeds(self, state, fps):
        """The pairs every decision also weighs (an MPC's warm start): the last decision's planned second control
        then xi_2's cycle's passive one, and xi_1's passive one then xi_2's. Without them random shooting never
        draws the gait's own control, and a hopper on its gait (V = 0) was steered off it (V 1.4 after one step)."""
        try:
            passive = self._passive(fps[0])
            after = passive if fps[1] is fps[0] else self._passive(fps[1])
        except NoLimitCycleError:
            return None
        u1 = [passive] if self.last is None or self.last.second is None else [np.array(self.last.second), passive]
        u1 = np.array(u1)
        u2 = np.tile(after, (len(u1), 1))
        return u1, u2, self._pairs(state, u1, u2, fps)

    def control_at(self, state, fixed_point, *, next_fixed_point=None) -> tuple[float, float, float]:
        t0 = time.perf_counter()
        state = np.array([float(v) for v in state])
        iv = self.footholds.intervals(state)
        if not len(iv):  # nowhere to land: the passive control at the reference angle, as good as any
            u = (0.2, 0.0, 0.0)
            self.last = NmpcControl(u, None, math.inf, 0, 0, (time.perf_counter() - t0) * 1000.0)
            return u
        budget = self.budget_ms / 1000.0
        best1, best2, best_v = None, None, math.inf
        self._fallback = self._forward = None
        rounds = evaluated = 0
        spread = SPREAD
        fps = (fixed_point, fixed_point if next_fixed_point is None else next_fixed_point)
        seeds = self._seeds(state, fps)
        if seeds is not None:
            evaluated += len(seeds[2])
            j = int(np.argmin(seeds[2]))
            if math.isfinite(seeds[2][j]):
                best1, best2, best_v = seeds[0][j], seeds[1][j], float(seeds[2][j])
        while True:
            if rounds == 0 or not math.isfinite(best_v):  # random shooting first, beside the seeds
                u1, u2, v = self._shoot(state, iv, fps)
            else:
                u1, u2, v = self._refine(state, best1, best2, spread, fps)
                spread = (spread[0] * SHRINK, spread[1] * SHRINK)
            rounds += 1
            evaluated += len(v)
            j = int(np.argmin(v))
            if best1 is None or v[j] < best_v:
                best1, best2, best_v = u1[j], u2[j], float(v[j])
            if time.perf_counter() - t0 >= budget:
                break
        if not math.isfinite(best_v):  # no pair landed twice: a valid first step, else a forward one, else passive
            best1 = self._fallback if self._fallback is not None else \
                self._forward[1] if self._forward is not None else self._nothing_landed(iv, fixed_point)
        u = tuple(float(c) for c in best1)
        second = tuple(float(c) for c in best2) if math.isfinite(best_v) else None
        self.last = NmpcControl(u, second, best_v, rounds, evaluated, (time.perf_counter() - t0) * 1000.0)
        return u

    def step_record(self):
        return {} if self.last is None else {"law_mode": FootholdMode.SOLVED if math.isfinite(self.last.v2)
                                             else FootholdMode.NO_FOOTHOLD}
