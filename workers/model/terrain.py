"""The ground the hopper runs on: segments [x_start, x_end, height] (m), heights relative to the start's
ground. Where no segment lies there is no ground (a gap, bottomless). A segment covers the closed interval
[x_start, x_end]; two segments may touch (x_end of one = x_start of the next: a step, whose vertical face is
the riser) but not overlap. The ground surface at x is the height of the segment under x; at a point two
touching segments share, it is the higher of the two (the corner is the top of the riser).

`Terrain.from_segments` / `Terrain.from_dict` validate what a user sends and raise `TerrainError` naming what
is wrong (which segment, which rule). The presets and the seeded generator (`generate(kind, seed=..)`,
`KINDS`) build courses: a flat run-up at height 0 from `RUN_UP_START` to `run_up`, the feature over the
course up to `length`, a flat run-out of `RUN_OUT` m at the last height. `flat()` is one segment at height 0
over `FLAT_HALF_WIDTH` either side of 0: on it every step is the flat model's.

`workers.model.descent` finds the foothold on a terrain; `workers.model.terrain_step` steps over it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: The largest number of segments a terrain may have (a 20 m course of 2 cm rough ground has 1,000).
MAX_SEGMENTS = 4096
#: flat(): ground from -FLAT_HALF_WIDTH to +FLAT_HALF_WIDTH (m): "everywhere" with finite ends.
FLAT_HALF_WIDTH = 1.0e6
#: Every generated course starts its run-up here (m), behind a start at X = 0 with its foot behind it.
RUN_UP_START = -2.0
#: Every generated course ends with this much flat ground beyond `length` (m), at the last height.
RUN_OUT = 5.0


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
        if isinstance(v, bool):
            raise TerrainError(where, f"{name} must be a number, got {v!r}")
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise TerrainError(where, f"{name} must be a number, got {v!r}") from None
        if not math.isfinite(f):
            raise TerrainError(where, f"{name} is not finite ({f})")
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


# --- presets and the generator ----------------------------------------------------------------------------

def flat() -> Terrain:
    """Flat ground at height 0 "everywhere" (±FLAT_HALF_WIDTH): every step on it is the flat model's."""
    return Terrain(((-FLAT_HALF_WIDTH, FLAT_HALF_WIDTH, 0.0),), "flat", "flat ground at height 0")


def _number(name: str, value) -> float:
    if isinstance(value, bool):
        raise TerrainError(name, f"must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise TerrainError(name, f"must be a number, got {value!r}") from None


def _positive(name: str, value) -> float:
    v = _number(name, value)
    if not (math.isfinite(v) and v > 0.0):
        raise TerrainError(name, f"must be a positive finite number, got {value!r}")
    return v


def _non_negative(name: str, value) -> float:
    v = _number(name, value)
    if not (math.isfinite(v) and v >= 0.0):
        raise TerrainError(name, f"must be a non-negative finite number, got {value!r}")
    return v


def _course(features: list[tuple[float, float, float]], *, run_up: float, name: str, description: str) -> Terrain:
    """A run-up at 0 from RUN_UP_START to run_up, the features, and RUN_OUT of flat ground touching the last
    feature, at its height."""
    last_end, last_h = (features[-1][1], features[-1][2]) if features else (run_up, 0.0)
    segs = [(RUN_UP_START, run_up, 0.0)] + features + [(last_end, last_end + RUN_OUT, last_h)]
    return Terrain(tuple(segs), name, description)


def _check_span(run_up: float, length: float) -> None:
    run_up, length = _number("run_up", run_up), _number("length", length)
    if not (math.isfinite(run_up) and run_up > RUN_UP_START):
        raise TerrainError("run_up", f"must be a finite number above RUN_UP_START = {RUN_UP_START:g}, got {run_up!r}")
    if not (math.isfinite(length) and length > run_up):
        raise TerrainError("length", f"must be a finite number beyond run_up = {run_up:g}, got {length!r}")


# Each feature builder lays its features from x0 until it reaches x1, starting at height `base`.

def _stairs_features(rng, x0, x1, base, step_height, tread, direction, max_flight):
    n = max(1, math.ceil((x1 - x0) / tread - 1e-9))
    rises: list[int] = []
    sign = -1 if direction == "down" else 1
    while len(rises) < n:
        flight = int(rng.integers(1, max_flight + 1)) if direction == "updown" else n
        rises.extend([sign] * flight)
        if direction == "updown":
            sign = -sign
    level = 0
    feats = []
    for j, s in enumerate(rises[:n]):
        level += s  # heights are whole multiples of step_height: no drift
        feats.append((x0 + j * tread, x0 + (j + 1) * tread, base + level * step_height))
    return feats


def _stones_features(rng, x0, x1, base, stone, gap, height_sigma):
    phase = float(rng.uniform(0.0, stone + gap))  # where the first gap opens: flat ground until then
    feats = [(x0, x0 + phase, base)] if phase > 0.0 else []
    x = x0 + phase + gap
    while True:
        h = base + (float(rng.normal(0.0, height_sigma)) if height_sigma > 0.0 else 0.0)
        feats.append((x, x + stone, h))
        x += stone + gap
        if x >= x1:
            return feats


def _rough_features(rng, x0, x1, base, segment, sigma):
    n = max(1, math.ceil((x1 - x0) / segment - 1e-9))
    hs = rng.normal(0.0, sigma, n) if sigma > 0.0 else np.zeros(n)
    return [(x0 + j * segment, x0 + (j + 1) * segment, base + float(hs[j])) for j in range(n)]


def _stairs_options(step_height, tread, direction, max_flight):
    step_height, tread = _positive("step_height", step_height), _positive("tread", tread)
    if direction not in ("up", "down", "updown"):
        raise TerrainError("direction", f"must be 'up', 'down' or 'updown', got {direction!r}")
    if isinstance(max_flight, bool) or int(max_flight) != max_flight or max_flight < 1:
        raise TerrainError("max_flight", f"must be a whole number of steps, at least 1, got {max_flight!r}")
    return step_height, tread, direction, int(max_flight)


def stairs(*, step_height: float = 0.1, tread: float = 0.5, direction: str = "updown", max_flight: int = 5,
           seed: int = 0, length: float = 20.0, run_up: float = 2.0) -> Terrain:
    """Stairs from x = run_up to `length`: every rise exactly `step_height` (m), every tread exactly `tread`
    (m). direction "up" (every step up), "down" (every step down) or "updown": flights alternating up and
    down, the first up, each of 1 to max_flight steps drawn from `seed` ("up" and "down" ignore the seed)."""
    opts = _stairs_options(step_height, tread, direction, max_flight)
    _check_span(run_up, length)
    feats = _stairs_features(np.random.default_rng(seed), run_up, length, 0.0, *opts)
    return _course(feats, run_up=run_up, name="stairs",
                   description=f"stairs {direction}: rise {opts[0]:g} m, tread {opts[1]:g} m, seed {seed}")


def stepping_stones(*, stone: float = 0.6, gap: float = 0.3, height_sigma: float = 0.0, seed: int = 0,
                    length: float = 20.0, run_up: float = 2.0) -> Terrain:
    """Stones exactly `stone` m long separated by gaps exactly `gap` m wide, from x = run_up to `length`. The
    seed places the first gap (flat ground until a phase drawn within one stone + gap) and, when
    height_sigma > 0, each stone's height from N(0, height_sigma) (m)."""
    stone, gap = _positive("stone", stone), _positive("gap", gap)
    height_sigma = _non_negative("height_sigma", height_sigma)
    _check_span(run_up, length)
    feats = _stones_features(np.random.default_rng(seed), run_up, length, 0.0, stone, gap, height_sigma)
    return _course(feats, run_up=run_up, name="stones",
                   description=f"stepping stones: stone {stone:g} m, gap {gap:g} m, seed {seed}")


def rough(*, segment: float = 0.25, sigma: float = 0.05, seed: int = 0, length: float = 20.0,
          run_up: float = 2.0) -> Terrain:
    """Rough ground from x = run_up to `length`: touching segments exactly `segment` m long, each at a height
    drawn independently from N(0, sigma) (m)."""
    segment, sigma = _positive("segment", segment), _non_negative("sigma", sigma)
    _check_span(run_up, length)
    feats = _rough_features(np.random.default_rng(seed), run_up, length, 0.0, segment, sigma)
    return _course(feats, run_up=run_up, name="rough",
                   description=f"rough ground: segment {segment:g} m, sigma {sigma:g} m, seed {seed}")


def mix(*, chunk: float = 4.0, step_height: float = 0.1, tread: float = 0.5, stone: float = 0.6,
        gap: float = 0.3, segment: float = 0.25, sigma: float = 0.05, seed: int = 0, length: float = 20.0,
        run_up: float = 2.0) -> Terrain:
    """From x = run_up to `length`, chunks of about `chunk` m, each drawn from the seed: stairs ("updown",
    flights of up to 5 steps), stepping stones or rough ground, with those parameters; each chunk starts at
    the height where the one before ended."""
    chunk = _positive("chunk", chunk)
    stair_opts = _stairs_options(step_height, tread, "updown", 5)
    stone, gap = _positive("stone", stone), _positive("gap", gap)
    segment, sigma = _positive("segment", segment), _non_negative("sigma", sigma)
    _check_span(run_up, length)
    rng = np.random.default_rng(seed)
    feats: list[tuple[float, float, float]] = []
    x, base = run_up, 0.0
    while x < length:
        kind = int(rng.integers(0, 3))
        if kind == 0:
            part = _stairs_features(rng, x, x + chunk, base, *stair_opts)
        elif kind == 1:
            part = _stones_features(rng, x, x + chunk, base, stone, gap, 0.0)
        else:
            part = _rough_features(rng, x, x + chunk, base, segment, sigma)
        feats.extend(part)
        x, base = part[-1][1], part[-1][2]
    return _course(feats, run_up=run_up, name="mix",
                   description=f"mix of stairs, stones and rough ground in {chunk:g} m chunks, seed {seed}")


#: The kinds the generator makes, by name: generate(kind, seed=.., **options).
KINDS = {"stairs": stairs, "stones": stepping_stones, "rough": rough, "mix": mix}


def generate(kind: str, *, seed: int = 0, **options) -> Terrain:
    """A seeded course of `kind` (KINDS, or "flat"); the same seed and options give the same terrain."""
    if kind == "flat":
        return flat()
    try:
        make = KINDS[kind]
    except KeyError:
        raise TerrainError("kind", f"must be one of 'flat', {', '.join(repr(k) for k in KINDS)}, got {kind!r}") \
            from None
    try:
        return make(seed=seed, **options)
    except TypeError as e:  # an option the kind does not take
        raise TerrainError("options", str(e)) from None


#: Named terrains with their default parameters (seed 0).
PRESETS = {
    "flat": flat(),
    "stairs-up": stairs(direction="up"),
    "stairs-down": stairs(direction="down"),
    "stairs": stairs(),
    "stones": stepping_stones(),
    "rough": rough(),
    "mix": mix(),
}
