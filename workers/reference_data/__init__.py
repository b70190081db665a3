"""The paper authors' published tables (pab47/HopperRRT), copied verbatim from shared/reference,
so that the demo and benchmarks can print the paper's figures beside ours on any machine.
Tests check these copies byte for byte against shared/reference."""

from __future__ import annotations

import csv
from functools import lru_cache
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).parent

#: The paper's 7 training limit cycles (apex velocity m/s, apex height m).
PAPER_FIXED_POINTS: tuple[tuple[float, float], ...] = (
    (2.0, 1.3), (2.0, 1.6), (3.0, 1.5), (4.0, 1.4), (4.0, 1.6), (5.0, 1.4), (5.0, 1.6),
)

#: The paper's grid of initial conditions per fixed point: levels x angles (linspace(0, 1, 5) x
#: linspace(0, 2 pi, 21), endpoint included), and its required decay alpha.
PAPER_GRID: tuple[int, int] = (5, 21)
PAPER_ALPHA = 0.9

#: Their run: 735 optimisations with SNOPT took 7,304 s (shared/reference/README.md).
PAPER_SECONDS = 7304.0

#: The paper's own policy on its Fig. 5(c) cycle (7, 1.3), measured from
#: paper_policy_test_7_1.3.csv (shared/reference/README.md; a test recomputes them).
PAPER_POLICY_FIG5: dict[tuple[float, float], dict[str, float]] = {
    (7.0, 1.3): {"n": 450, "below_0_1": 0.676, "below_0_3": 0.980, "decreased": 0.998, "max_v_next": 0.349},
}

#: The paper's planning scenarios (Fig. 6 and 7): start, goal, steps the paper needed.
PAPER_SCENARIOS: tuple[tuple[tuple[float, float], tuple[float, float], int], ...] = (
    ((2.0, 1.3), (5.0, 1.3), 5),
    ((5.0, 1.3), (2.0, 1.3), 5),
    ((2.0, 1.3), (4.0, 1.6), 5),
    ((5.0, 1.3), (2.0, 1.6), 6),
)


@lru_cache(maxsize=None)
def load_table(name: str = "paper_table.csv") -> dict[str, np.ndarray]:
    """A reference CSV as a dict of column arrays (floats)."""
    with open(DATA_DIR / name, newline="") as f:
        rows = list(csv.DictReader(f))
    return {key: np.array([float(r[key]) for r in rows]) for key in rows[0]}


def paper_theta_star() -> dict[tuple[float, float], float]:
    """The paper's theta* per fixed point."""
    t = load_table("paper_limit_cycles.csv")
    return {(float(a), float(b)): float(c) for a, b, c in zip(t["fixed_xdot"], t["fixed_y"], t["theta_star"])}
