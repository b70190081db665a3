"""An optimisation job's sampler of initial conditions per fixed point, typed: a grid of level values x angles
in the region of attraction, or n random states from a seed. One count, and one decoding of the stored form.

The stored form (a job's JSON parameters): {"kind": "grid", "level_values": [...], "angles": A} or
{"kind": "random", "n": N, "seed": S}. Jobs stored before it wrote {"kind": "grid", "levels": L, "angles": A},
L a count (levels linspace(0, c, L)) or a list of level values; they read as the same grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence, Union

from workers.model import OrbitalLyapunov
from workers.model.lyapunov import InitialConditions, evenly_spaced_levels


@dataclass(frozen=True)
class GridSampler:
    """The grid: each level value V = level of the ellipse x angles linspace(0, 2 pi, angles) on it."""

    level_values: tuple[float, ...]
    angles: int
    kind: Literal["grid"] = "grid"

    def __post_init__(self) -> None:
        object.__setattr__(self, "level_values", tuple(float(v) for v in self.level_values))
        object.__setattr__(self, "angles", int(self.angles))
        if not self.level_values or self.angles < 1:
            raise ValueError("a grid needs levels >= 1 and angles >= 1")

    @property
    def count(self) -> int:
        """Initial conditions per fixed point."""
        return len(self.level_values) * self.angles

    def check(self, c: float) -> None:
        if any(not (0.0 <= v <= c) for v in self.level_values):
            raise ValueError(f"grid levels must lie in [0, c = {c}], got {list(self.level_values)}")

    def initial_conditions(self, lyapunov: OrbitalLyapunov, fixed_point, index: int) -> InitialConditions:
        return lyapunov.grid(fixed_point, self.level_values, self.angles)

    def same_grid(self, level_values: Sequence[float], angles: int, *, tol: float = 1e-12) -> bool:
        """This grid by value: the same angles and level values (within tol), however it was given."""
        return (self.angles == angles and len(self.level_values) == len(level_values)
                and all(abs(a - b) <= tol for a, b in zip(self.level_values, level_values)))

    def as_dict(self) -> dict:
        return {"kind": self.kind, "level_values": list(self.level_values), "angles": self.angles}


@dataclass(frozen=True)
class RandomSampler:
    """n states uniform (by area) in V <= c, one stream per fixed point from the seed and the point's place."""

    n: int
    seed: int = 0
    kind: Literal["random"] = "random"

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", int(self.n))
        object.__setattr__(self, "seed", int(self.seed))
        if self.n < 1:
            raise ValueError("random sampling needs n >= 1")

    @property
    def count(self) -> int:
        """Initial conditions per fixed point."""
        return self.n

    def check(self, c: float) -> None:
        pass

    def initial_conditions(self, lyapunov: OrbitalLyapunov, fixed_point, index: int) -> InitialConditions:
        # the seed and the point's place in the job: a resumed job draws the very same samples
        return lyapunov.random(fixed_point, self.n, seed=[self.seed, index])

    def as_dict(self) -> dict:
        return {"kind": self.kind, "n": self.n, "seed": self.seed}


Sampler = Union[GridSampler, RandomSampler]


def requested_sampler(*, grid: tuple[int, int], levels: Sequence[float] | None = None, random: int | None = None,
                      seed: int = 0, c: float = OrbitalLyapunov().c) -> Sampler:
    """The sampler a job request names (its published fields): `random` states per fixed point from `seed`
    when asked, else the grid: the explicit level values `levels`, or grid[0] evenly spaced in [0, c], x grid[1]
    angles."""
    if random is not None:
        return RandomSampler(n=random, seed=seed)
    return GridSampler(level_values=levels or evenly_spaced_levels(grid[0], c), angles=grid[1])


def read_sampler(d: dict, c: float) -> Sampler:
    """The sampler of a stored job's parameters, old form or new (module docstring); c: the job's ellipse
    level, which an old grid's count of levels spreads over. ValueError when it does not read."""
    kind = d.get("kind")
    if kind == "random":
        return RandomSampler(n=d.get("n", 0), seed=d.get("seed", 0))
    if kind != "grid":
        raise ValueError(f"unknown sampler {kind!r} (grid or random)")
    if "level_values" in d:
        values = d["level_values"]
    else:  # stored before level_values: a count or a list, under one word
        levels = d.get("levels", 0)
        values = levels if isinstance(levels, (list, tuple)) else evenly_spaced_levels(levels, c)
    if any(not math.isfinite(float(v)) for v in values):
        raise ValueError(f"grid levels must be finite, got {list(values)}")
    return GridSampler(level_values=values, angles=d.get("angles", 0))
