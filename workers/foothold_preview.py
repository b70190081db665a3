"""The foothold-aware law's candidate controls (workers/terrain_control.py), simulated in one batch on its model.

`PreviewGrid.of(law, state, fixed_point, iv)`: PREVIEW_ANGLES angles inside each admissible interval times the force
pairs PREVIEW_FORCES (shares of the actuator bounds), each candidate's next apex, V there (relative to its foothold),
its validity and MCOT. The law uses it twice in a decision that needs more than the first solve:

- `screen(j, v_now, bounds)`: which decay bounds a candidate inside interval j meets, each with the cheapest
  candidate meeting it (with none, the candidate with the least V when it lowers V): the starts of that
  interval's solves, which try the tight decay only where a candidate meets it, and none where no candidate
  lowers V (such solves ran to their iteration cap and failed);
- `choose(law)`: the one-step preview's pick, the smallest V at the next apex among candidates whose next apex is
  valid with admissible angles of at least PREVIEW_WIDTH; with none, the widest footing among valid ones. The
  widths are found in V order, a chunk at a time, until the first feasible one: the same pick as finding every
  candidate's (tests/workers/test_terrain_control.py compares them), at a fraction of the intervals' cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: A next state is a feasible start for the step after when its admissible angles span at least this (rad).
PREVIEW_WIDTH = 0.02
#: The candidates: angles per admissible interval, and the actuator forces as shares of their bounds.
PREVIEW_ANGLES = 5
PREVIEW_FORCES = (0.0, 0.05, 0.3)
#: An interval none of whose candidates meets a decay bound is still solved from its best one when that one's V
#: is at most this share of V now (the grid is coarse; SLSQP from a start that gains finds the bound's controls).
#: The trade-off (bench.terrain, 20 courses): inf (every interval where a candidate lands) kept 0.5 m gaps at 20
#: and 17 of 20 courses (16 before; 1.0: 18 and 13) but not the p99's gain.
SCREEN_RATIO = 1.0
#: Next states whose admissible angles are found at once while looking for the first feasible one.
WIDTH_CHUNK = 8


def preview_candidates(iv: np.ndarray, bounds_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(controls, the interval row each lies in): PREVIEW_ANGLES angles inside each row, times PREVIEW_FORCES."""
    f = np.array(PREVIEW_FORCES)
    forces = np.array(np.meshgrid(f * bounds_hi[0], f * bounds_hi[1], indexing="ij")).reshape(2, -1).T
    rows, owner = [], []
    for j, (lo, hi, *_) in enumerate(iv):
        pad = 0.02 * (hi - lo)
        for th in np.linspace(lo + pad, hi - pad, PREVIEW_ANGLES):
            rows.append(np.c_[np.full(len(forces), th), forces])
            owner.append(np.full(len(forces), j))
    return np.vstack(rows), np.concatenate(owner)


@dataclass
class PreviewGrid:
    cand: np.ndarray  # (n, 3) controls
    owner: np.ndarray  # (n,) the interval row of each (-1: a solve's answer)
    next_states: np.ndarray
    heights: np.ndarray  # the foothold's h of each (NaN where the descent failed)
    ok: np.ndarray
    valid: np.ndarray  # the next apex in the valid states, relative to its foothold
    v: np.ndarray  # V at the next apex relative to its foothold (inf where the step failed)
    mcot: np.ndarray

    @classmethod
    def of(cls, law, state, fixed_point, cand: np.ndarray, owner: np.ndarray) -> "PreviewGrid":
        b = law.model.batch(np.tile(state, (len(cand), 1)), cand, parallel=False)
        rel = np.c_[b.next_states[:, 1], b.next_states[:, 2] - b.descent.height]
        v = np.where(b.ok, law.lyapunov.value(np.nan_to_num(rel), np.asarray(fixed_point, float)), np.inf)
        return cls(cand, owner, b.next_states, b.descent.height, b.ok, law.valid_next(b.next_states, b.descent.height),
                   v, b.step.mcot)

    def extended(self, law, state, fixed_point, controls) -> "PreviewGrid":
        """The grid with these controls (the solves' answers) before its own candidates, as the preview had them."""
        if not len(controls):
            return self
        o = PreviewGrid.of(law, state, fixed_point, np.asarray(controls, float), np.full(len(controls), -1))
        return PreviewGrid(*(np.concatenate([getattr(o, k), getattr(self, k)]) for k in
                             ("cand", "owner", "next_states", "heights", "ok", "valid", "v", "mcot")))

    def screen(self, j: int, v_now: float, bounds: tuple[float, ...], rtol: float) -> list[tuple[float, tuple]]:
        """For interval j: [(a decay bound (a share of V now) some candidate inside it meets, the cheapest that
        meets it), ...] from the smallest bound; with none met, [(the largest bound, the candidate with the smallest
        V)] when that V is below SCREEN_RATIO V now; else []: no start worth a solve there."""
        mine = np.flatnonzero((self.owner == j) & self.ok)
        if not mine.size:
            return []
        out = []
        for bound in sorted(bounds):
            rows = mine[self.v[mine] <= bound * v_now * (1.0 + rtol)]
            if rows.size:
                out.append((bound, tuple(float(c) for c in self.cand[rows[int(np.argmin(self.mcot[rows]))]])))
        if not out:
            k = mine[int(np.argmin(self.v[mine]))]
            if self.v[k] <= SCREEN_RATIO * v_now:
                out.append((max(bounds), tuple(float(c) for c in self.cand[k])))
        return out

    def choose(self, law) -> tuple[int, float]:
        """(the preview's pick, the admissible angles' measure at its next apex)."""
        width = np.full(len(self.cand), -1.0)  # -1: not found (a valid row's is found before it is compared)
        order = np.flatnonzero(self.valid)
        order = order[np.argsort(self.v[order], kind="stable")]
        for k in range(0, len(order), WIDTH_CHUNK):
            rows = order[k:k + WIDTH_CHUNK]
            width[rows] = law.next_width(self.next_states[rows])
            good = rows[width[rows] >= PREVIEW_WIDTH]
            if good.size:
                return int(good[0]), float(width[good[0]])
        # no feasible next state: the widest footing among valid ones, then any step that lands
        j = int(np.argmax(np.where(self.valid, width, -1.0) + np.where(self.ok, 0.0, -1.0)))
        return j, float(max(width[j], 0.0) if self.valid[j] else law.next_width(self.next_states[j:j + 1])[0])
