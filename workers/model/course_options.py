"""The options of the course generator (workers/model/terrain_courses.py): each kind's options with their type and
range, and the number of segments a course of them has, known before anything is built (a course of 1e9 m or of
1e-9 m segments is refused as such, not by running out of memory).

`checked(kind, options)` answers the options as numbers (or the direction's text) or raises TerrainError naming the
option: one the kind does not take (listing those it takes), a bool or text where a number belongs, a number out of
its range, or options whose course would have more than MAX_SEGMENTS segments.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from workers.model.terrain import MAX_SEGMENTS, TerrainError

#: Every generated course starts its run-up here (m), behind a start at X = 0 with its foot behind it.
RUN_UP_START = -2.0
#: Every generated course ends with this much flat ground beyond its last feature (m), at its height.
RUN_OUT = 5.0
#: The longest course (m): a hundred kilometres, far beyond any plan; the segment count bounds it sooner.
MAX_LENGTH = 1.0e5


@dataclass(frozen=True)
class Number:
    """A real number (not a bool, not text) in [low, high]; `low_open`: above low."""

    low: float
    high: float
    low_open: bool = False
    whole: bool = False

    def check(self, name: str, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise TerrainError(name, f"must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise TerrainError(name, f"must be finite, got {value!r}")
        if self.whole and v != int(v):
            raise TerrainError(name, f"must be a whole number, got {value!r}")
        if v < self.low or v > self.high or (self.low_open and v == self.low):
            raise TerrainError(name, f"must lie in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}] "
                                     f"({self.unit}), got {value!r}")
        return int(v) if self.whole else v

    @property
    def unit(self) -> str:
        return "steps" if self.whole else "m"


@dataclass(frozen=True)
class Choice:
    values: tuple[str, ...]

    def check(self, name: str, value):
        if value not in self.values:
            raise TerrainError(name, f"must be one of {', '.join(map(repr, self.values))}, got {value!r}")
        return value


PITCH = Number(1e-3, 100.0)  # a tread, stone, gap or segment: a millimetre to 100 m
HEIGHT = Number(0.0, 10.0, low_open=True)  # a rise (m)
SIGMA = Number(0.0, 10.0)  # a spread of heights (m)
SPAN = {"length": Number(RUN_UP_START, MAX_LENGTH, low_open=True),
        "run_up": Number(RUN_UP_START, MAX_LENGTH, low_open=True)}

#: Each kind's options: their types and ranges (length must also lie beyond run_up).
OPTIONS = {
    "flat": {},
    "stairs": {"step_height": HEIGHT, "tread": PITCH, "direction": Choice(("up", "down", "updown")),
               "max_flight": Number(1, 1000, whole=True), **SPAN},
    "stones": {"stone": PITCH, "gap": PITCH, "height_sigma": SIGMA, **SPAN},
    "rough": {"segment": PITCH, "sigma": SIGMA, **SPAN},
    "mix": {"chunk": Number(1e-3, MAX_LENGTH), "step_height": HEIGHT, "tread": PITCH, "stone": PITCH, "gap": PITCH,
            "segment": PITCH, "sigma": SIGMA, **SPAN},
}


def _pitched(span: float, pitch: float) -> int:
    """Features of `pitch` laid until they reach `span` (the builders' own count)."""
    return max(1, math.ceil(span / pitch - 1e-9))


def _stones(span: float, stone: float, gap: float) -> int:
    """At most: the flat ground up to the first gap, and the stones (most when that phase is 0)."""
    return 1 + max(1, math.ceil((span - gap) / (stone + gap))) + 1


def feature_count(kind: str, o: dict) -> int:
    """The features of a course of these options (checked): exact for stairs and rough, an upper bound for stones
    (the phase is the seed's) and mix (every chunk counted as its densest kind, as many chunks as the shortest one
    allows)."""
    span = o["length"] - o["run_up"]
    if kind == "stairs":
        return _pitched(span, o["tread"])
    if kind == "rough":
        return _pitched(span, o["segment"])
    if kind == "stones":
        return _stones(span, o["stone"], o["gap"])
    c, gap = o["chunk"], o["gap"]
    per_chunk = max(_pitched(c, o["tread"]), _pitched(c, o["segment"]), _stones(c, o["stone"], gap))
    shortest = min(c, max(c - gap, o["stone"] + gap))  # a stones chunk may end a gap short of its length
    return math.ceil(span / shortest) * per_chunk


def refuse_unknown(kind: str, options) -> None:
    """TerrainError naming an option the kind does not take, and listing those it takes."""
    table = OPTIONS[kind]
    unknown = sorted(set(options) - set(table))
    if unknown:
        takes = f"its options: {', '.join(table)}" if table else "it takes none"
        raise TerrainError(f"options.{unknown[0]}", f"{kind} takes no option {unknown[0]!r}; {takes}")


def checked(kind: str, options: dict) -> dict:
    """A builder's options (every one of the kind's), each checked (TerrainError naming it), and the course's segment
    count within MAX_SEGMENTS: before anything is built."""
    refuse_unknown(kind, options)
    out = {name: OPTIONS[kind][name].check(f"options.{name}", value) for name, value in options.items()}
    if out["length"] <= out["run_up"]:
        raise TerrainError("options.length", f"must lie beyond run_up = {out['run_up']:g}, got {out['length']!r}")
    n = feature_count(kind, out) + 2  # the run-up and the run-out
    if n > MAX_SEGMENTS:
        raise TerrainError("options", f"the {kind} course would have {'up to ' if kind in ('stones', 'mix') else ''}"
                                      f"{n} segments ({out['length'] - out['run_up']:g} m of features), more than "
                                      f"MAX_SEGMENTS = {MAX_SEGMENTS}: shorten length or lengthen its pieces")
    return out
