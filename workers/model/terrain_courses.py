"""Courses on which to run: the presets and the seeded generator of terrains.

`generate(kind, seed=.., **options)` (kinds in `KINDS`, and "flat") builds a course: a flat run-up at
height 0 from `RUN_UP_START` to `run_up`, the feature from there to `length`, and `RUN_OUT` m of flat ground
touching the last feature, at its height. The same seed and options give the same terrain. `PRESETS` names
a few with their default parameters.
"""

from __future__ import annotations

import inspect
import math

import numpy as np

from workers.model.course_options import OPTIONS, RUN_OUT, RUN_UP_START, checked, refuse_unknown  # noqa: F401
from workers.model.terrain import Terrain, TerrainError, flat


def _course(features: list[tuple[float, float, float]], *, run_up: float, name: str, description: str) -> Terrain:
    """A run-up at 0 from RUN_UP_START to run_up, the features, and RUN_OUT of flat ground touching the last
    feature, at its height."""
    last_end, last_h = (features[-1][1], features[-1][2]) if features else (run_up, 0.0)
    segs = [(RUN_UP_START, run_up, 0.0)] + features + [(last_end, last_end + RUN_OUT, last_h)]
    try:
        return Terrain(tuple(segs), name, description)
    except TerrainError as exc:  # heights beyond COORD_LIMITS (a long climb of high steps): the options' doing
        raise TerrainError("options", f"the {name} course leaves a terrain's bounds ({exc}): lower its heights "
                                      "or shorten it") from None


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


def stairs(*, step_height: float = 0.1, tread: float = 0.5, direction: str = "updown", max_flight: int = 5,
           seed: int = 0, length: float = 20.0, run_up: float = 2.0) -> Terrain:
    """Stairs from x = run_up to `length`: every rise exactly `step_height` (m), every tread exactly `tread`
    (m). direction "up" (every step up), "down" (every step down) or "updown": flights alternating up and
    down, the first up, each of 1 to max_flight steps drawn from `seed` ("up" and "down" ignore the seed)."""
    o = checked("stairs", dict(step_height=step_height, tread=tread, direction=direction, max_flight=max_flight,
                               length=length, run_up=run_up))
    feats = _stairs_features(np.random.default_rng(seed), o["run_up"], o["length"], 0.0, o["step_height"], o["tread"],
                             o["direction"], o["max_flight"])
    return _course(feats, run_up=o["run_up"], name="stairs", description=f"stairs {direction}: rise "
                   f"{o['step_height']:g} m, tread {o['tread']:g} m, seed {seed}")


def stepping_stones(*, stone: float = 0.6, gap: float = 0.3, height_sigma: float = 0.0, seed: int = 0,
                    length: float = 20.0, run_up: float = 2.0) -> Terrain:
    """Stones exactly `stone` m long separated by gaps exactly `gap` m wide, from x = run_up to `length`. The
    seed places the first gap (flat ground until a phase drawn within one stone + gap) and, when
    height_sigma > 0, each stone's height from N(0, height_sigma) (m)."""
    o = checked("stones", dict(stone=stone, gap=gap, height_sigma=height_sigma, length=length, run_up=run_up))
    stone, gap, run_up = o["stone"], o["gap"], o["run_up"]
    feats = _stones_features(np.random.default_rng(seed), run_up, o["length"], 0.0, stone, gap, o["height_sigma"])
    return _course(feats, run_up=run_up, name="stones",
                   description=f"stepping stones: stone {stone:g} m, gap {gap:g} m, seed {seed}")


def rough(*, segment: float = 0.25, sigma: float = 0.05, seed: int = 0, length: float = 20.0,
          run_up: float = 2.0) -> Terrain:
    """Rough ground from x = run_up to `length`: touching segments exactly `segment` m long, each at a height
    drawn independently from N(0, sigma) (m)."""
    o = checked("rough", dict(segment=segment, sigma=sigma, length=length, run_up=run_up))
    segment, sigma, run_up = o["segment"], o["sigma"], o["run_up"]
    feats = _rough_features(np.random.default_rng(seed), run_up, o["length"], 0.0, segment, sigma)
    return _course(feats, run_up=run_up, name="rough",
                   description=f"rough ground: segment {segment:g} m, sigma {sigma:g} m, seed {seed}")


def mix(*, chunk: float = 4.0, step_height: float = 0.1, tread: float = 0.5, stone: float = 0.6,
        gap: float = 0.3, segment: float = 0.25, sigma: float = 0.05, seed: int = 0, length: float = 20.0,
        run_up: float = 2.0) -> Terrain:
    """From x = run_up to `length`, chunks of about `chunk` m, each drawn from the seed: stairs ("updown",
    flights of up to 5 steps), stepping stones or rough ground, with those parameters; each chunk starts at
    the height where the one before ended."""
    o = checked("mix", dict(chunk=chunk, step_height=step_height, tread=tread, stone=stone, gap=gap, segment=segment,
                            sigma=sigma, length=length, run_up=run_up))
    chunk, stone, gap, segment, sigma = o["chunk"], o["stone"], o["gap"], o["segment"], o["sigma"]
    stair_opts = (o["step_height"], o["tread"], "updown", 5)
    run_up, length = o["run_up"], o["length"]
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
    if kind not in OPTIONS:
        raise TerrainError("kind", f"must be one of 'flat', {', '.join(repr(k) for k in KINDS)}, got {kind!r}")
    refuse_unknown(kind, options)  # listing the kind's options (flat takes none)
    return flat() if kind == "flat" else KINDS[kind](seed=seed, **options)


#: Each preset's kind and the options it sets (seed 0; the kind's defaults for the rest: preset_parameters).
PRESET_OPTIONS = {
    "flat": ("flat", {}),
    "stairs-up": ("stairs", {"direction": "up"}),
    "stairs-down": ("stairs", {"direction": "down"}),
    "stairs": ("stairs", {}),
    "stones": ("stones", {}),
    "rough": ("rough", {}),
    "mix": ("mix", {}),
}

#: Named terrains with their default parameters (seed 0), each under its preset's name (a plan on stairs-up named
#: its terrain "stairs", the kind's name, found by a new user's trial).
PRESETS = {name: Terrain(t.segments, name, t.description) for name, t in
           ((name, generate(kind, **options)) for name, (kind, options) in PRESET_OPTIONS.items())}


def preset_parameters(name: str) -> dict:
    """Every parameter a preset was built with: its kind's defaults (the builder's signature), the seed among them,
    with the preset's own options over them (flat has none)."""
    kind, options = PRESET_OPTIONS[name]
    if kind not in KINDS:
        return {}
    defaults = {p.name: p.default for p in inspect.signature(KINDS[kind]).parameters.values()}
    return {**defaults, **options}
