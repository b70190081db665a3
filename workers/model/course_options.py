"""The options of the course generator (workers/model/terrain_courses.py): each kind's options with their type and
range, and the number of segments a course of them has, known before anything is built (a course of 1e9 m or of
1e-9 m segments is refused as such, not by running out of memory).

`checked(kind, options)` answers the options as numbers (or the direction's text) or raises TerrainError naming the
option: one the kind does not take (listing those it takes), a bool or text where a number belongs, a number out of
its range (the message gives the range and why it is that), or options whose course would have more than
MAX_SEGMENTS segments.

The ranges are the ground a hopper of leg length L0 = 1 m (the paper's) can meaningfully face: its planning box has
apexes up to 2 L0 over their ground at up to 7 m/s, and a course beyond that is walls, chasms or no ground at all (a
trial generated stairs of 10 m rises, accepted).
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
#: The leg length the ranges are in (m): the paper's hopper (workers/model/params.py), its box's apexes
#: xdot in [0, 7] m/s and y in (L0, 2 L0].
L0 = 1.0
#: The longest course (m): a kilometre, over 150 of the box's longest hops (about 6.5 m: 7 m/s over a flight from
#: 2 L0) and thousands of its slow ones; the terrain bench's courses are 20 m. The segment count bounds it sooner.
MAX_LENGTH = 1000.0 * L0


@dataclass(frozen=True)
class Number:
    """A real number (not a bool, not text) in [low, high]; `low_open`: above low; `why`: what a hopper meets
    beyond the range (said with it)."""

    low: float
    high: float
    low_open: bool = False
    whole: bool = False
    why: str = ""

    def check(self, name: str, value):
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise TerrainError(name, f"must be a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise TerrainError(name, f"must be finite, got {value!r}")
        if self.whole and v != int(v):
            raise TerrainError(name, f"must be a whole number, got {value!r}")
        if v < self.low or v > self.high or (self.low_open and v == self.low):
            raise TerrainError(name, f"must lie in {self.interval} ({self.unit}), got {value!r}"
                                     f"{' (' + self.why + ')' if self.why else ''}")
        return int(v) if self.whole else v

    @property
    def interval(self) -> str:
        return f"{'(' if self.low_open else '['}{self.low:g}, {self.high:g}]"

    @property
    def unit(self) -> str:
        return "steps" if self.whole else "m"


@dataclass(frozen=True)
class Choice:
    values: tuple[str, ...]

    @property
    def interval(self) -> str:
        return "|".join(self.values)

    def check(self, name: str, value):
        if value not in self.values:
            raise TerrainError(name, f"must be one of {', '.join(map(repr, self.values))}, got {value!r}")
        return value


# A tread, stone or rough segment: a twentieth of the leg (5 cm; the bound was 1 mm, a point foot's numerical
# artefact, no ground a 1 m leg meets) to 10 L0 (longer is flat ground with a rare edge: that is `length`'s to say).
PITCH = Number(0.05 * L0, 10.0 * L0, why="shorter than L0/20 is no ground a leg of L0 = 1 m meets, longer than 10 L0 "
                                         "flat ground with a rare edge")
# A gap: the box's longest flight spans about 6.5 L0 (7 m/s from an apex 2 L0 up); wider than 3 L0, only the upper
# half of its speeds crosses it (a flight at 3.5 m/s spans about 3.2 m): a chasm, not a foothold problem.
GAP = Number(0.05 * L0, 3.0 * L0, why="narrower than L0/20 is a crack to a leg of L0 = 1 m, wider than 3 L0 "
                                      "crossed only in the upper half of the box's speeds: its longest flight spans "
                                      "about 6.5 L0")
# A rise: an apex is at most 2 L0 over its ground (the box) and must be more than L0 over the ground under it (a
# start on a terrain: service/usecases/terrains.check_terrain_start), so a rise of L0 leaves no apex over both treads;
# half of it leaves the box's upper half (y in (1.5 L0, 2 L0]) to climb with.
HEIGHT = Number(0.0, 0.5 * L0, low_open=True, why="a rise over L0/2 is a wall to a leg of L0 = 1 m: an apex is at "
                                                  "most 2 L0 over its ground and more than L0 over the next")
# A spread of heights: with sigma = 0.2 L0 two neighbours differ (their difference has sigma sqrt 2) by more than the
# highest rise, 0.5 L0, about once in 13; a wider spread is mostly walls.
SIGMA = Number(0.0, 0.2 * L0, why="beyond 0.2 L0 (L0 = 1 m) neighbours differ by more than the highest rise, L0/2, "
                                  "more than once in 13: mostly walls")
SPAN = {"length": Number(RUN_UP_START, MAX_LENGTH, low_open=True, why="1000 L0 (L0 = 1 m) is over 150 of the box's "
                                                                       "longest hops"),
        # flat ground to settle a gait on before the features: a hundred leg lengths is dozens of hops
        "run_up": Number(RUN_UP_START, 100.0 * L0, low_open=True, why="100 L0 (L0 = 1 m) of flat ground is dozens of "
                                                                      "hops to settle a gait on")}
# A flight of stairs: 20 of the highest rises climb 10 L0 at once, a course's height and not its steps.
FLIGHT = Number(1, 20, whole=True, why="20 of the highest rises, L0/2 each (L0 = 1 m), climb 10 L0 in one flight")
# A mix's chunk: at least a tread or a stone (their defaults: 0.5 and 0.6 L0); longer than 50 L0, a course of one
# kind (generate that kind).
CHUNK = Number(0.5 * L0, 50.0 * L0, why="a chunk holds a tread or a stone at least (L0/2, L0 = 1 m), and one longer "
                                        "than 50 L0 is a course of one kind: generate that kind")

#: Each kind's options: their types and ranges (length must also lie beyond run_up).
OPTIONS = {
    "flat": {},
    "stairs": {"step_height": HEIGHT, "tread": PITCH, "direction": Choice(("up", "down", "updown")),
               "max_flight": FLIGHT, **SPAN},
    "stones": {"stone": PITCH, "gap": GAP, "height_sigma": SIGMA, **SPAN},
    "rough": {"segment": PITCH, "sigma": SIGMA, **SPAN},
    "mix": {"chunk": CHUNK, "step_height": HEIGHT, "tread": PITCH, "stone": PITCH, "gap": GAP, "segment": PITCH,
            "sigma": SIGMA, **SPAN},
}


def described(kind: str) -> str:
    """A kind's options with their ranges (lengths in m), as a request's schema says them."""
    return ", ".join(f"{name} {t.interval}" for name, t in OPTIONS[kind].items()) or "none"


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
