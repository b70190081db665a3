"""Robots: add one (its fields, a preset, or a dynamically similar image of a stored one), list, show, and
resolve the robot a request names. Everything computed belongs to one robot (issue 31); the paper's hopper is
`paper`, stored by the migration.

A robot is checked by workers.model.robot.Robot (RobotError names the field: a 422 here); a taken name is a 409;
a preset's name belongs to that preset (so a request naming `small` means the preset's numbers wherever it is
read). A robot that rows use cannot change: there is no route to change or delete one, a new one is added.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

from service.usecases.context import Context
from service.usecases.errors import Conflict, InvalidRequest, NotFound
from service.usecases.fields import Finite, Number
from workers.model.robot import DEFAULT_ROBOT, NAME_PATTERN, PRESETS, Robot, RobotError

#: A robot's name in a request (body or query): what Robot accepts.
RobotName = Annotated[str, StringConstraints(pattern=NAME_PATTERN.pattern, max_length=40)]
#: The `robot` field of every request that starts or lists work: a stored robot's name, the paper's by default.
ROBOT_FIELD = Field(DEFAULT_ROBOT, description="the robot (GET /robots): its model, actuator limits, regions of "
                                               "attraction and planning box; 404 when none has this name")
PresetName = Literal[tuple(PRESETS)]  # type: ignore[valid-type]
Positive = Number(gt=0)
Range = tuple[Finite, Finite]


class RobotParamsBody(BaseModel):
    """The model's numbers (HopperParams); an absent one is the paper's."""

    model_config = ConfigDict(extra="forbid")

    m: Positive | None = Field(None, description="mass (kg)")
    g: Positive | None = Field(None, description="gravity (m/s^2)")
    l0: Positive | None = Field(None, description="leg length (m)")
    k: Positive | None = Field(None, description="leg stiffness (N/m)")
    eps: Number(ge=0) | None = Field(None, description="smoothing of the energy integrand (W)")
    t_max: Positive | None = Field(None, description="stance time limit (s)")


RULES = ("each range's low lies below its high; the lowest apex height y_range[0] is at least the leg length l0; "
         "theta lies inside (-1.57, 1.57) rad; the name is not taken (409) and not a preset's with other numbers (409)")


class RobotRequest(BaseModel):
    """A robot to add: a preset by name, the image of a stored robot under (lam, mu), or its fields (an absent field
    is the paper's value)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={
        "description": "A robot to add: a preset by name ({\"preset\": \"small\"}), the dynamically similar image of "
                       "a stored robot (scale_from, lam, mu and a name), or its fields (an absent one is the paper's). "
                       f"422 naming the field when {RULES.split('; the name')[0]}; 409 when the name is taken."})

    preset: PresetName | None = Field(None, description="a preset robot by name (its numbers; `name` may not differ)")
    scale_from: RobotName | None = Field(None, description="a stored robot: the new one is its image with the leg "
                                         "lam times and the mass mu times its own (gravity kept)")
    lam: Positive | None = Field(None, description="with scale_from: the length scale")
    mu: Positive | None = Field(None, description="with scale_from: the mass scale")
    name: RobotName | None = Field(None, description="1-40 lower-case letters, digits, '-' or '_'")
    params: RobotParamsBody | None = None
    theta: Range | None = Field(None, description="foot angle bounds (rad), inside (-1.57, 1.57)")
    p_c_max: Positive | None = Field(None, description="largest compression force P_c (N)")
    p_r_max: Positive | None = Field(None, description="largest restitution force P_r (N)")
    s1: Positive | None = Field(None, description="assumed region of attraction's speed semi-axis (m/s)")
    s2: Positive | None = Field(None, description="assumed region of attraction's height semi-axis (m)")
    xdot_range: Range | None = Field(None, description="planning box: apex speeds (m/s)")
    y_range: Range | None = Field(None, description="planning box: apex heights (m), the lowest at least l0")
    description: Annotated[str, StringConstraints(max_length=2000)] | None = None

    def fields_given(self) -> dict:
        out = {k: v for k, v in self.model_dump(exclude={"preset", "scale_from", "lam", "mu"}).items() if v is not None}
        if self.params is not None:
            out["params"] = {k: v for k, v in self.params.model_dump().items() if v is not None}
        return out


class RobotView(BaseModel):
    """A stored robot: its numbers (Robot.as_dict) and the scales derived from them."""

    id: int
    name: str
    created_at: datetime | None = None
    description: str = ""
    params: dict[str, float]
    theta: list[float]
    p_c_max: float
    p_r_max: float
    s1: float
    s2: float
    xdot_range: list[float]
    y_range: list[float]
    time_unit: float = Field(description="sqrt(l0 / g) (s)")
    force_unit: float = Field(description="the solver's force scale, 1.25 m g (N)")
    usage: dict[str, int] | None = Field(None, description="rows per table that belong to it (GET /robots/{name})")


def robot_of(spec: dict) -> Robot:
    """The Robot of a stored or requested spec; InvalidRequest naming the field when it is not one."""
    try:
        return Robot.from_dict(spec)
    except RobotError as exc:
        raise InvalidRequest(f"{exc.field}: {exc.message}") from None
    except (TypeError, ValueError) as exc:
        raise InvalidRequest(str(exc)) from None


def _view(rec, usage: dict[str, int] | None = None) -> RobotView:
    robot = robot_of(rec.spec)
    return RobotView(id=rec.id, created_at=rec.created_at, usage=usage, time_unit=robot.time_unit,
                     force_unit=robot.force_unit, **robot.as_dict())


def require_robot(ctx: Context, name: str | None) -> tuple[int, Robot]:
    """The stored robot `name` (the paper's when None): its row id and its Robot; NotFound naming the robots there are."""
    name = name or DEFAULT_ROBOT
    rec = ctx.store.robots.get(name)
    if rec is None:
        known = ", ".join(r.name for r in ctx.store.robots.list()[:20])
        hint = f" (add it: `hopper robots add` or POST /robots{'; one of the presets' if name in PRESETS else ''})"
        raise NotFound(f"no robot named {name!r}; the stored robots: {known or 'none'}{hint}")
    return rec.id, robot_of(rec.spec)


def robot_id_of(ctx: Context, name: str | None) -> int | None:
    """A listing's filter: the robot's row id, None for no filter (name None); NotFound for an unknown name."""
    return None if name is None else require_robot(ctx, name)[0]


def robot_by_id(ctx: Context, robot_id: int) -> Robot:
    rec = ctx.store.robots.get_id(robot_id)
    if rec is None:
        raise NotFound(f"no robot with id {robot_id}")
    return robot_of(rec.spec)


def robot_names(ctx: Context) -> dict[int, str]:
    """Robot row id -> name (what the pages and listings show beside a row's robot_id)."""
    return {r.id: r.name for r in ctx.store.robots.list()}


def requested_robot(ctx: Context, req: RobotRequest) -> Robot:
    """The robot a request describes (before it is stored): InvalidRequest naming the field when it is not one."""
    given = req.fields_given()
    if req.preset is not None:
        if req.scale_from is not None or set(given) - {"name"}:
            raise InvalidRequest("preset: give a preset alone (or with its own name); to change it, give the fields "
                                 "without preset")
        if given.get("name", req.preset) != req.preset:
            raise InvalidRequest(f"name: the preset is named {req.preset!r}")
        return PRESETS[req.preset]
    if req.scale_from is not None or req.lam is not None or req.mu is not None:
        missing = [k for k in ("scale_from", "lam", "mu", "name") if getattr(req, k) is None]
        if missing:
            raise InvalidRequest(f"{missing[0]}: a scaled robot needs scale_from, lam, mu and name")
        if set(given) - {"name", "description"}:
            raise InvalidRequest(f"{sorted(set(given) - {'name', 'description'})[0]}: a scaled robot takes its numbers "
                                 "from scale_from (give scale_from, lam, mu, name and a description only)")
        _, source = require_robot(ctx, req.scale_from)
        try:
            return source.scaled(req.lam, req.mu, req.name, req.description or
                                 f"{source.name} scaled by lam = {req.lam:g}, mu = {req.mu:g}")
        except RobotError as exc:
            raise InvalidRequest(f"{exc.field}: {exc.message}") from None
    if "name" not in given:
        raise InvalidRequest("name: a robot needs a name (or give a preset)")
    return robot_of(given)


def add_robot(ctx: Context, req: RobotRequest) -> RobotView:
    """Store a new robot; InvalidRequest (naming the field) when it is not physical or consistent, Conflict when its
    name is taken or is a preset's with other numbers. One insert: nothing half-stored."""
    from db.errors import AlreadyExists

    robot = requested_robot(ctx, req)
    if ctx.store.robots.get(robot.name) is not None:
        raise Conflict(f"a robot named {robot.name!r} exists already (GET /robots/{robot.name}); robots are not "
                       "changed: add one under a new name")
    preset = PRESETS.get(robot.name)
    if preset is not None and preset != robot:
        raise Conflict(f"{robot.name!r} is a preset's name; add the preset ({{\"preset\": \"{robot.name}\"}}, "
                       f"`hopper robots add --preset {robot.name}`) or choose another name")
    try:
        rec = ctx.store.robots.add(robot.as_dict())
    except AlreadyExists:  # added by another request meanwhile
        raise Conflict(f"a robot named {robot.name!r} exists already") from None
    return _view(rec)


class RobotDeleted(BaseModel):
    name: str
    deleted: bool = True


def delete_robot(ctx: Context, name: str) -> RobotDeleted:
    """Delete a robot no row uses (one added by mistake); Conflict with what uses it otherwise (what was computed for
    it stays true only with its numbers), and for the paper's hopper, the robot every request names by default."""
    from db.errors import InUse

    if name == DEFAULT_ROBOT:
        raise Conflict(f"{name!r} is the default robot (every request without a robot names it): it is never deleted")
    try:
        deleted = ctx.store.robots.delete(name)
    except InUse as exc:
        raise Conflict(f"{exc}; its rows per table: {exc.usage}") from None
    if not deleted:
        raise NotFound(f"no robot named {name!r} (GET /robots lists them)")
    return RobotDeleted(name=name)


def list_robots(ctx: Context) -> list[RobotView]:
    return [_view(r) for r in ctx.store.robots.list()]


def show_robot(ctx: Context, name: str) -> RobotView:
    """A robot with its usage (rows per table that belong to it)."""
    rec = ctx.store.robots.get(name)
    if rec is None:
        raise NotFound(f"no robot named {name!r} (GET /robots lists them)")
    return _view(rec, usage=ctx.store.robots.usage(rec.id))


__all__ = ["ROBOT_FIELD", "RobotDeleted", "RobotName", "RobotRequest", "RobotView", "add_robot", "delete_robot", "list_robots",
           "require_robot", "robot_by_id", "robot_id_of", "robot_names", "robot_of", "show_robot"]
