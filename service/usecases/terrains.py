"""Terrains (issue 32): the ground a plan runs on, by id, by a preset's name or inline; stored, so a plan and its
executions name it (plans.terrain_id; NULL is flat ground). One place decides what a terrain reference means and
what is wrong with one (a 422 naming the segment and the rule: workers/model/terrain.TerrainError), and what a start
on it must satisfy (above the ground under it, the goal position ahead of it).

Presets (workers.model.terrain_courses.PRESETS) are stored under their names on first use; `flat` is stored by the
migration (id 1). A terrain sent inline is stored once per segments (db: its key), when the plan that uses it is; a
stored terrain with those segments (a preset's, a named one's) is its row.
"""

from __future__ import annotations

import math
import reprlib
from datetime import datetime
from typing import Annotated, Any

from pydantic import (BaseModel, ConfigDict, Field, StringConstraints, TypeAdapter, ValidationError, WrapValidator,
                      model_validator)

from service.usecases.context import Context
from service.usecases.errors import Conflict, InvalidRequest, NotFound
from service.usecases.fields import JsonId, Page, PageQuery, Whole
from service.usecases.terrain_presets import PRESETS_PATH, check_kind, shape
from workers.model import terrain_courses
from workers.model.course_options import OPTIONS, described
from workers.model.terrain import COORD_LIMITS, MAX_SEGMENTS, Terrain, TerrainError

# not digits only: /terrains/{id} reads digits as an id, so such a name could not be opened by name
TerrainName = Annotated[str, StringConstraints(pattern=r"^([a-z]|[0-9]+[a-z_-])[a-z0-9_-]*$", max_length=60)]
#: The schema of the segments (what a JSON Schema can say of them; Terrain says the rest, naming the segment).
SEGMENTS_SCHEMA = {"type": "array", "minItems": 1, "items": {"type": "array", "minItems": 3, "maxItems": 3,
                                                            "items": {"type": "number"}}}
SEGMENTS_DESCRIPTION = (f"ground segments [x_start, x_end, height] (m), heights relative to the start's ground; x not "
                        f"covered is a gap. 422 naming the segment when one is reversed, empty, not finite, beyond |x| <= "
                        f"{COORD_LIMITS['x']:g} m or |height| <= {COORD_LIMITS['height']:g} m, or overlaps another, "
                        f"or when there are none or more than MAX_SEGMENTS = {MAX_SEGMENTS}")


#: What a terrain's 422 also answers (no JSON schema of the segments can say it).
RULE = ("each segment's x_end lies after its x_start, every number is finite, |x| <= "
        f"{COORD_LIMITS['x']:g} m, |height| <= {COORD_LIMITS['height']:g} m, no two segments overlap, at most "
        f"MAX_SEGMENTS = {MAX_SEGMENTS}; give the segments or generate, not both; a name is not a preset's nor "
        "'presets' (a 422 too: no stored state decides it); a name taken is a 409")


def terrain_of(segments, *, name: str = "", description: str = "", where: str = "terrain") -> Terrain:
    """The Terrain of raw segments; InvalidRequest naming the part and the rule when they are not one."""
    try:
        return Terrain.from_segments(segments, name=name, description=description)
    except TerrainError as exc:
        raise InvalidRequest(f"{where}.{exc.field}: {exc.message}") from None


class InlineTerrain(BaseModel):
    """A terrain sent in a request: its segments (checked by workers.model.terrain.Terrain)."""

    model_config = ConfigDict(extra="forbid")

    segments: list[Any] = Field(description=SEGMENTS_DESCRIPTION, examples=[[[-2.0, 2.0, 0.0], [2.0, 20.0, 0.1]]],
                                json_schema_extra=SEGMENTS_SCHEMA)
    description: Annotated[str, StringConstraints(max_length=2000)] | None = None

    @model_validator(mode="after")
    def _a_terrain(self):
        try:
            Terrain.from_segments(self.segments)
        except TerrainError as exc:
            raise ValueError(f"{exc.field}: {exc.message}") from None
        return self


def _one_terrain(v, handler):
    """A terrain reference checked as the one kind its JSON type says (an error names that kind's rule only)."""
    if isinstance(v, InlineTerrain):
        return v
    if isinstance(v, dict):
        kind = InlineTerrain
    elif isinstance(v, str):
        kind = TerrainName
    elif isinstance(v, (int, float)) and not isinstance(v, bool):
        kind = JsonId
    else:
        # reprlib: the value cut short (a bare list of 4,097 segments was echoed whole)
        raise ValueError(f"must be a terrain's id, a name or {{\"segments\": [...]}}, got {reprlib.repr(v)}")
    try:
        return TypeAdapter(kind).validate_python(v)
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(p) for p in e["loc"])
        raise ValueError(f"{where + ': ' if where else ''}{e['msg'].removeprefix('Value error, ')}") from None


#: What a request's "terrain" may be: a stored terrain's id, a preset's or a stored terrain's name, or the segments.
TerrainRef = Annotated[JsonId | TerrainName | InlineTerrain, WrapValidator(_one_terrain)]
TERRAIN_FIELD = Field(None, description="the ground to plan on: a stored terrain's id (GET /terrains), a preset's "
                      f"name ({', '.join(terrain_courses.PRESETS)}) or a stored one's, or {{\"segments\": [...]}}; "
                      "absent: flat ground, the plan as without terrains (start [xdot, y])")


class GeneratedTerrain(BaseModel):
    """A seeded course of workers.model.terrain_courses.generate: its kind and options."""

    model_config = ConfigDict(extra="forbid")

    kind: str = Field(description=f"one of {', '.join(terrain_courses.KINDS)} (a preset's name, flat among them, is "
                      "a 422: a preset is planned on by its name, GET /terrains/presets)")
    seed: Whole(ge=0, le=2**31 - 1) = 0
    options: dict[str, Any] = Field(default_factory=dict, description="the kind's options, each checked by "
                                    "workers/model/course_options.py (its type and range, the ground a leg of l0 = "
                                    "1 m meets; 422 naming the option, its value and its range, or an option the "
                                    "kind does not take, listing those it takes): " + "; ".join(
                                        f"{k}: {described(k)}" for k in OPTIONS),
                                    json_schema_extra={"additionalProperties": {"type": ["number", "string"]}})


class TerrainRequest(BaseModel):
    """A terrain to store: its segments, or a generated course; a name (unique) or none."""

    model_config = ConfigDict(extra="forbid")

    name: TerrainName | None = Field(None, description="1-60 lower-case letters, digits, '-' or '_', not digits only (not a preset's)")
    segments: list[Any] | None = Field(None, description=SEGMENTS_DESCRIPTION, examples=[[[-2.0, 2.0, 0.0]]])
    generate: GeneratedTerrain | None = None
    description: Annotated[str, StringConstraints(max_length=2000)] | None = None


class TerrainView(BaseModel):
    id: int
    name: str | None
    created_at: datetime | None = None
    n_segments: int
    x_range: list[float] = Field(description="[first x_start, last x_end] (m)")
    height_range: list[float] = Field(description="[lowest, highest] segment height (m)")
    gaps: int = Field(description="gaps between segments")
    kind: str | None = None
    options: dict | None = None
    description: str = ""
    segments: list[list[float]] | None = Field(None, description="the segments (GET /terrains/{id}; not in listings)")
    usage: dict[str, int] | None = Field(None, description="plans and executions that ran on it (GET /terrains/{id})")


TerrainsPage = Page[TerrainView]


def _view(rec, *, full: bool = False) -> TerrainView:
    return TerrainView(id=rec.id, name=rec.name, created_at=rec.created_at,
                       **shape(Terrain.from_segments(rec.segments)), kind=rec.kind, options=rec.options,
                       description=rec.description, segments=rec.segments if full else None)


def resolve_terrain(ctx: Context, ref) -> tuple[Terrain, object]:
    """The Terrain a request names, and how to store it: a callable returning its row (called when the plan is
    stored: nothing is stored for a request refused). NotFound for an unknown id or name."""
    store = ctx.store
    if isinstance(ref, InlineTerrain) or isinstance(ref, dict):
        body = ref if isinstance(ref, InlineTerrain) else InlineTerrain.model_validate(ref)
        t = terrain_of(body.segments, description=body.description or "")
        return t, lambda: store.terrains.inline(t.segments, description=t.description)
    if isinstance(ref, int) and not isinstance(ref, bool):
        rec = store.terrains.get_id(ref)
        if rec is None:
            raise NotFound(f"no terrain with id {ref} (GET /terrains lists them)")
        return terrain_of(rec.segments, name=rec.name or ""), lambda: rec
    preset = terrain_courses.PRESETS.get(ref)
    if preset is not None:
        return preset, lambda: store.terrains.named(ref, preset.segments, description=preset.description)
    rec = store.terrains.get(ref)
    if rec is None:
        raise NotFound(f"no terrain named {ref!r}; the presets: {', '.join(terrain_courses.PRESETS)} (or a stored "
                       "terrain's id or name: GET /terrains)")
    return terrain_of(rec.segments, name=rec.name or ""), lambda: rec


def check_terrain_start(terrain: Terrain, start, goal_x: float | None, *, l0: float) -> None:
    """InvalidRequest naming the field when the start (X, xdot, Y) lies over a gap or its body is not above the
    ground under it by more than the leg length l0 (the toe would be in the ground at any angle), or when the goal
    position lies behind it or beyond the terrain's last ground (no step lands there)."""
    if len(start) != 3:
        raise InvalidRequest(f"start: on a terrain the start is [X, xdot, Y] (3 numbers), got {len(start)}")
    X, _, Y = (float(v) for v in start)
    if not all(math.isfinite(float(v)) for v in start):
        raise InvalidRequest(f"start: {list(start)} is not finite")
    h = float(terrain.height_at(X))
    if not math.isfinite(h):
        raise InvalidRequest(f"start: X = {X:g} m lies over a gap: there is no ground under the body")
    if not Y - h > l0:
        raise InvalidRequest(f"start: the body at Y = {Y:g} m is {Y - h:g} m above the ground under it (height "
                             f"{h:g} m at X = {X:g}), not above the leg length l0 = {l0:g} m")
    if goal_x is not None and goal_x < X:
        raise InvalidRequest(f"goal_x: {goal_x:g} m lies behind the start's X = {X:g} m")
    end = terrain.x_range[1]
    if goal_x is not None and goal_x > end:  # no stance lands beyond the last ground: the goal is unreachable
        raise InvalidRequest(f"goal_x: {goal_x:g} m lies beyond the terrain's last ground, which ends at {end:g} m")


def add_terrain(ctx: Context, req: TerrainRequest) -> TerrainView:
    """Store a terrain (its segments, or a generated course); InvalidRequest naming what is wrong (a preset's name
    among it: a fixed rule, as the name's pattern is, the same on every store), Conflict for a name taken (what is
    stored decides). One insert: nothing half-stored."""
    from db.errors import AlreadyExists

    if (req.segments is None) == (req.generate is None):
        raise InvalidRequest("segments: give the segments or generate (one of them)")
    kind = options = None
    if req.generate is not None:
        g = req.generate
        check_kind(g.kind)
        try:
            t = terrain_courses.generate(g.kind, seed=g.seed, **g.options)
        except TerrainError as exc:
            raise InvalidRequest(f"generate.{exc.field}: {exc.message}") from None
        kind, options = g.kind, {"seed": g.seed, **g.options}
    else:
        t = terrain_of(req.segments, where="terrain")
    if req.name in terrain_courses.PRESETS:
        raise InvalidRequest(f"name: {req.name!r} is a preset's name (its segments are the preset's): choose "
                             "another name")
    if req.name == PRESETS_PATH:  # GET /terrains/presets answers the list: a terrain so named is not found by name
        raise InvalidRequest(f"name: {req.name!r} names the list of presets (GET /terrains/presets): choose another "
                             "name")
    try:
        rec = ctx.store.terrains.add(t.segments, name=req.name, kind=kind, options=options,
                                     description=req.description or t.description)
    except AlreadyExists:
        raise Conflict(f"a terrain named {req.name!r} exists already (GET /terrains)") from None
    return _view(rec, full=True)


def list_terrains(ctx: Context, query: PageQuery = PageQuery()) -> TerrainsPage:
    recs = ctx.store.terrains.list(limit=query.limit, offset=query.offset)
    return TerrainsPage.of(query, [_view(r) for r in recs], ctx.store.terrains.count())


def _record(ctx: Context, ref: int | str):
    """The stored terrain of an id or a name; NotFound naming it."""
    rec = ctx.store.terrains.get_id(ref) if isinstance(ref, int) else ctx.store.terrains.get(ref)
    if rec is not None:
        return rec
    if isinstance(ref, int):
        raise NotFound(f"no terrain with id {ref} (GET /terrains lists them)")
    unused = " (a preset is stored on its first use, by a plan on it)" if ref in terrain_courses.PRESETS else ""
    raise NotFound(f"no stored terrain named {ref!r}{unused} (GET /terrains lists them)")


#: A listing's terrain filter: a stored terrain's id (digits) or its name.
TerrainFilter = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_-]+$", max_length=60)]


def terrain_id_of(ctx: Context, ref: str | None) -> int | None:
    """A listing's filter: the terrain's row id, by its id or its name (None: no filter); NotFound naming an unknown
    one. `flat` (or its id) also selects what was stored without a terrain (db.terrain_spec.on_terrain)."""
    if ref is None:
        return None
    return _record(ctx, int(ref) if ref.isdigit() else ref).id


def terrain_names(ctx: Context, ids) -> dict[int, str | None]:
    """Terrain row id -> name (None: unnamed), for the ids a listing's rows name (beside their terrain_id)."""
    return {i: rec.name for i in ids if (rec := ctx.store.terrains.get_id(i)) is not None}


def show_terrain(ctx: Context, ref: int | str) -> TerrainView:
    """A stored terrain by its id or its name."""
    rec = _record(ctx, ref)
    view = _view(rec, full=True)
    view.usage = ctx.store.terrains.usage(rec.id)
    return view


class TerrainDeleted(BaseModel):
    id: int
    name: str | None
    deleted: bool = True


def delete_terrain(ctx: Context, ref: int | str) -> TerrainDeleted:
    """Delete a stored terrain no plan or execution ran on (what ran on it names it: plans.terrain_id); Conflict
    naming those that did, and for `flat`, the ground of every flat plan (never deleted). A preset deleted is
    stored again on its next use."""
    rec = _record(ctx, ref)
    if rec.name == "flat":
        raise Conflict("'flat' is the ground of every plan without a terrain: it is never deleted")
    users = ctx.store.terrains.delete(rec.id)
    if users is None:
        raise NotFound(f"no terrain with id {rec.id} (GET /terrains lists them)")
    if users:
        counts = ctx.store.terrains.usage(rec.id)
        named = "; ".join(f"{counts.get(t, len(ids))} {t} ({', '.join(map(str, ids))}"
                          f"{', ...' if counts.get(t, 0) > len(ids) else ''})" for t, ids in users.items())
        raise Conflict(f"terrain {rec.id}{' ' + repr(rec.name) if rec.name else ''} is used by {named}: it is kept")
    return TerrainDeleted(id=rec.id, name=rec.name)
