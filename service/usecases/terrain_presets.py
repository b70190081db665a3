"""The presets (workers.model.terrain_courses.PRESETS) as the service lists them (`hopper terrains presets`,
GET /terrains/presets), and what a generated course's kind may be: the generator's kinds, not a preset's name."""

from __future__ import annotations

import reprlib
from typing import Any

from pydantic import BaseModel, Field

from service.usecases.errors import InvalidRequest
from workers.model import terrain_courses
from workers.model.terrain import Terrain

#: The name GET /terrains/presets takes from the names a terrain can have (its by-name route would never find it).
PRESETS_PATH = "presets"


def shape(t: Terrain) -> dict:
    """What a view says of a terrain's ground: its segments' count, x range, heights and gaps."""
    heights = t.heights
    return dict(n_segments=len(t.segments), x_range=list(t.x_range),
                height_range=[float(heights.min()), float(heights.max())], gaps=len(t.gaps()))


class PresetView(BaseModel):
    """A preset: planned on by its name, stored on its first use."""

    name: str
    kind: str = Field(description=f"the generator's kind it is built as (one of {', '.join(terrain_courses.KINDS)}), "
                      "or flat")
    parameters: dict[str, Any] = Field(description="every parameter it is built with: its kind's defaults, the seed "
                                       "among them, and its own (none for flat)")
    description: str
    n_segments: int
    x_range: list[float] = Field(description="[first x_start, last x_end] (m)")
    height_range: list[float] = Field(description="[lowest, highest] segment height (m)")
    gaps: int = Field(description="gaps between segments")


def list_presets() -> list[PresetView]:
    """The presets in their order, each with its kind, parameters, description and ground."""
    return [PresetView(name=name, kind=terrain_courses.PRESET_OPTIONS[name][0],
                       parameters=terrain_courses.preset_parameters(name), description=t.description, **shape(t))
            for name, t in terrain_courses.PRESETS.items()]


def check_kind(kind: str) -> None:
    """InvalidRequest unless the generator makes `kind` (terrain_courses.KINDS). "flat" is a preset (stored as
    terrain 1), not a course: generating it stored another copy of flat ground per request, its seed recorded though
    nothing draws from it; a preset's name says to plan on the preset."""
    if kind in terrain_courses.KINDS:
        return
    kinds = ", ".join(map(repr, terrain_courses.KINDS))
    if kind in terrain_courses.PRESETS:
        raise InvalidRequest(f"generate.kind: {kind!r} is a preset, not a kind of course: plan on it by its name "
                             f"(\"terrain\": {kind!r}; hopper plan --terrain {kind}); the kinds: {kinds}")
    raise InvalidRequest(f"generate.kind: must be one of {kinds}, got {reprlib.repr(kind)}")
