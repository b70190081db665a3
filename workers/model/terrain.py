"""The ground the hopper runs on: segments [x_start, x_end, height] (m), heights relative to the start's
ground. Where no segment lies there is no ground (a gap, bottomless). A segment covers the closed interval
[x_start, x_end]; two segments may touch (x_end of one = x_start of the next: a step, whose vertical face is
the riser) but not overlap. The ground surface at x is the height of the segment under x; at a point two
touching segments share, it is the higher of the two (the corner is the top of the riser).

`Terrain.from_segments` / `Terrain.from_dict` validate what a user sends and raise `TerrainError` naming what
is wrong (which segment, which rule). `flat()` is one segment at height 0 over `FLAT_HALF_WIDTH` either side
of 0: on it every step is the flat model's.

`workers.model.terrain_courses` holds the presets and the seeded generator; `workers.model.descent` finds the
foothold on a terrain; `workers.model.terrain_step` steps over it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: The largest number of segments a terrain may have (a 20 m course of 2 cm rough ground has 1,000).
MAX_SEGMENTS = 4096
#: flat(): ground from -FLAT_HALF_WIDTH to +FLAT_HALF_WIDTH (m): "everywhere" with finite ends.
FLAT_HALF_WIDTH = 1.0e6
#: The bounds of every terrain's numbers (m): segment ends |x| <= X_LIMIT, heights |h| <= HEIGHT_LIMIT. flat()'s ends
#: are the largest x any ground needs; a hopper with a leg of about a metre never climbs or drops a kilometre.
#: Beyond them a number is a typo (1e308) whose arithmetic in the descent overflows or loses all precision.
COORD_LIMITS = {"x": FLAT_HALF_WIDTH, "height": 1.0e3}


class TerrainError(ValueError):
    """Segments that are not a terrain; `field` names the offending part ("segments", "segments[3]"),
    `message` says which rule it breaks."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field = field_name
        self.message = message


def _segment(i: int, raw) -> tuple[float, float, float]:
    where = f"segments[{i}]"
    if isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__") or len(raw) != 3:
        raise TerrainError(where, f"must be [x_start, x_end, height], got {raw!r}")
    values = []
    for name, v in zip(("x_start", "x_end", "height"), raw):
        if isinstance(v, (bool, str, bytes)):  # float("5") would take a string: a number is asked for
            raise TerrainError(where, f"{name} must be a number, got {v!r}")
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise TerrainError(where, f"{name} must be a number, got {v!r}") from None
        if not math.isfinite(f):
            raise TerrainError(where, f"{name} is not finite ({f})")
        bound = COORD_LIMITS["height" if name == "height" else "x"]
        if abs(f) > bound:
            raise TerrainError(where, f"{name} = {f:g} m lies beyond ±{bound:g} m (COORD_LIMITS)")
        values.append(f)
    a, b, h = values
    if b < a:
        raise TerrainError(where, f"is reversed: x_end {b:g} is before x_start {a:g}")
    if b == a:
        raise TerrainError(where, f"is empty: x_start = x_end = {a:g} (a segment must have a length)")
    return a, b, h


@dataclass(frozen=True)
class Terrain:
    """Validated ground segments, sorted by x_start. Build with `from_segments` or `from_dict` (or a
    preset); `segments` is a tuple of (x_start, x_end, height)."""

    segments: tuple[tuple[float, float, float], ...]
    name: str = ""
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        raw = self.segments
        if isinstance(raw, (str, bytes)) or not hasattr(raw, "__len__"):
            raise TerrainError("segments", f"must be a list of [x_start, x_end, height], got {raw!r}")
        if len(raw) == 0:
            raise TerrainError("segments", "is empty: a terrain needs at least one segment of ground")
        if len(raw) > MAX_SEGMENTS:
            raise TerrainError("segments", f"has {len(raw)} segments, more than MAX_SEGMENTS = {MAX_SEGMENTS}")
        parsed = [_segment(i, s) for i, s in enumerate(raw)]
        order = sorted(range(len(parsed)), key=lambda i: (parsed[i][0], parsed[i][1]))
        for prev, nxt in zip(order, order[1:]):
            (a0, b0, _), (a1, b1, _) = parsed[prev], parsed[nxt]
            if a1 < b0:
                raise TerrainError(f"segments[{nxt}]", f"overlaps segments[{prev}]: [{a1:g}, {b1:g}] starts at "
                                                       f"{a1:g}, before [{a0:g}, {b0:g}] ends at {b0:g}")
        segs = tuple(parsed[i] for i in order)
        object.__setattr__(self, "segments", segs)
        arr = np.array(segs, dtype=np.float64).reshape(-1, 3)
        arr.setflags(write=False)
        object.__setattr__(self, "_array", arr)
        for i, name in enumerate(("_starts", "_ends", "_heights")):  # contiguous columns for the kernels
            col = np.ascontiguousarray(arr[:, i])
            col.setflags(write=False)
            object.__setattr__(self, name, col)

    # --- construction -----------------------------------------------------------------------------------
    @classmethod
    def from_segments(cls, segments, *, name: str = "", description: str = "") -> "Terrain":
        return cls(tuple(segments) if isinstance(segments, list) else segments, name, description)

    @classmethod
    def from_dict(cls, d) -> "Terrain":
        """From {"segments": [[x_start, x_end, height], ...], "name"?: str, "description"?: str}."""
        if not isinstance(d, dict):
            raise TerrainError("terrain", f"must be an object with \"segments\", got {d!r}")
        unknown = set(d) - {"segments", "name", "description"}
        if unknown:
            raise TerrainError("terrain", f"unknown field(s) {sorted(unknown)}")
        if "segments" not in d:
            raise TerrainError("segments", "is missing")
        return cls.from_segments(d["segments"], name=str(d.get("name", "")), description=str(d.get("description", "")))

    def as_dict(self) -> dict:
        return {"name": self.name, "segments": [list(s) for s in self.segments], "description": self.description}

    # --- the arrays the descent takes ---------------------------------------------------------------------
    @property
    def array(self) -> np.ndarray:
        """(n, 3) read-only: x_start, x_end, height per row, sorted."""
        return self._array

    @property
    def starts(self) -> np.ndarray:
        return self._starts

    @property
    def ends(self) -> np.ndarray:
        return self._ends

    @property
    def heights(self) -> np.ndarray:
        return self._heights

    @property
    def x_range(self) -> tuple[float, float]:
        return float(self._array[0, 0]), float(self._array[-1, 1])

    def __len__(self) -> int:
        return len(self.segments)

    # --- queries ------------------------------------------------------------------------------------------
    def segment_index(self, x) -> np.ndarray | int:
        """The index (into `segments`) of the segment under x, -1 over a gap; at a shared end the higher
        segment. Scalar in, int out; array in, int array out."""
        xs = np.asarray(x, dtype=np.float64)
        a = self._array
        i = np.searchsorted(a[:, 0], xs, side="right") - 1  # the last segment starting at or before x
        ic = np.clip(i, 0, len(a) - 1)
        on = (i >= 0) & (xs <= a[ic, 1])
        # x equal to the end of the segment before i (touching at x): the higher of the two
        ip = np.clip(i - 1, 0, len(a) - 1)
        on_prev = (i >= 1) & (xs <= a[ip, 1])
        prefer_prev = on_prev & ((~on) | (a[ip, 2] > a[ic, 2]))
        out = np.where(prefer_prev, ip, np.where(on, ic, -1))
        return int(out) if out.ndim == 0 else out

    def height_at(self, x) -> np.ndarray | float:
        """The ground surface at x (m), NaN over a gap. Scalar in, float out; array in, array out."""
        i = np.asarray(self.segment_index(x))
        h = np.where(i >= 0, self._array[np.maximum(i, 0), 2], np.nan)
        return float(h) if h.ndim == 0 else h

    def is_ground(self, x) -> np.ndarray | bool:
        i = np.asarray(self.segment_index(x))
        return bool(i >= 0) if i.ndim == 0 else i >= 0

    def gaps(self) -> list[tuple[float, float]]:
        """The gaps between segments, (x_start, x_end) in order; beyond `x_range` there is no ground either."""
        a = self._array
        return [(float(a[i, 1]), float(a[i + 1, 0])) for i in range(len(a) - 1) if a[i + 1, 0] > a[i, 1]]


def flat() -> Terrain:
    """Flat ground at height 0 "everywhere" (±FLAT_HALF_WIDTH): every step on it is the flat model's."""
    return Terrain(((-FLAT_HALF_WIDTH, FLAT_HALF_WIDTH, 0.0),), "flat", "flat ground at height 0")
