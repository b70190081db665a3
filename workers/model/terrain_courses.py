"""Courses on which to run: the presets and the seeded generator of terrains.

`generate(kind, seed=.., **options)` (kinds in `KINDS`, and "flat") builds a course: a flat run-up at
height 0 from `RUN_UP_START` to `run_up`, the feature from there to `length`, and `RUN_OUT` m of flat ground
touching the last feature, at its height. The same seed and options give the same terrain. `PRESETS` names
a few with their default parameters.
"""

from __future__ import annotations

import math

import numpy as np

from workers.model.terrain import Terrain, TerrainError, flat

#: Every generated course starts its run-up here (m), behind a start at X = 0 with its foot behind it.
RUN_UP_START = -2.0
#: Every generated course ends with this much flat ground beyond its last feature (m), at its height.
RUN_OUT = 5.0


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
