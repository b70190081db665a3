"""Field types shared by the use cases' request models: each rule on an input is written here once.

Request bodies are JSON: a number field takes a JSON number only (not true, not "3"), a yes/no
field true or false only. Query and path parameters arrive as text and are parsed (Id, Limit, Offset).
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Annotated, Generic, TypeVar

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, Strict, StrictBool, WithJsonSchema, create_model

from db.store import MAX_ID

T = TypeVar("T")


#: A number in a request body: a JSON number only (not true, not "3"). Strict mode rejects them where a
#: BeforeValidator would hide the bounds stacked on the type from the JSON schema ("ge" instead of "minimum").
Finite = Annotated[float, Strict(), Field(allow_inf_nan=False)]


def Number(**bounds) -> type:
    """A number in a request body with its bounds (gt, le, ...): a JSON number only, as Finite."""
    return Annotated[float, Strict(), Field(allow_inf_nan=False, **bounds)]


def _whole_number(v):
    if isinstance(v, (bool, str, bytes)):
        raise ValueError("must be a whole number")
    if isinstance(v, float) and v.is_integer():
        return int(v)  # JSON Schema's integer: 3.0 is one
    return v


def Whole(**bounds) -> type:
    """A whole number in a request body, with its bounds (ge, le, ...): a JSON number without a
    fraction (3 or 3.0; not 3.5, true or "3"). The bounds sit inside the validator, where the JSON
    schema shows them as minimum/maximum."""
    return Annotated[int, Field(**bounds), BeforeValidator(_whole_number)]


Int = Whole()
#: A yes/no field of a request body: true or false only (not 0, 1 or "yes").
Flag = StrictBool
#: An apex state (xdot m/s, y m).
Pair = tuple[Finite, Finite]
#: A row id named in a request body.
JsonId = Whole(ge=1, le=MAX_ID, description="a row id")
#: A random seed: numpy's generators take non-negative integers.
#: (at most 2^53 - 1: the largest integer every JSON client and schema tool holds exactly).
MAX_SEED = 2**53 - 1
Seed = Whole(ge=0, le=MAX_SEED, description="seed of the random numbers (>= 0)")
#: A control law answered at one state without a trial's history (workers/control_laws.py FUNNEL_LAWS): the names
#: POST /control's `method` and a funnels job's `controller` take, as an execution's `controller` does.
OneStepLaw = typing.Literal["policy", "online"]

#: A row id in a path or query: positive, and small enough for every back end (SQLite integers are 64-bit).
Id = Annotated[int, Field(ge=1, le=MAX_ID, description="a row id")]
Limit = Annotated[int, Field(ge=1, le=1000, description="rows per page")]
Offset = Annotated[int, Field(ge=0, le=MAX_ID, description="rows to skip")]


class PageQuery(BaseModel):
    """The paging fields of every listing (its filters are added by the listing's own query)."""

    model_config = ConfigDict(extra="forbid")

    limit: Limit = 100
    offset: Offset = 0


class Page(BaseModel, Generic[T]):
    """Every paged answer: one page of items, and how many there are in all."""

    total: int = Field(description="items matching the query, on every page")
    limit: int
    offset: int
    items: list[T]

    @classmethod
    def of(cls, query: PageQuery, items: list, total: int) -> "Page":
        return cls(total=total, limit=query.limit, offset=query.offset, items=items)


def state_in(box, min_height: float, what: str):
    """An apex state that must be a valid planning state: the JSON schema shows the box, the
    validator (the caller's) gives the message."""
    schema = {"type": "array", "minItems": 2, "maxItems": 2, "description": what, "prefixItems": [
        {"type": "number", "minimum": box.xdot[0], "maximum": box.xdot[1], "description": "apex velocity (m/s)"},
        {"type": "number", "minimum": max(box.y[0], min_height), "maximum": box.y[1],
         "exclusiveMinimum": min_height, "description": "apex height (m), above the leg length l0"}]}
    return Annotated[Pair, WithJsonSchema(schema)]


def view_of(record: type, name: str, *, doc: str, exclude: tuple[str, ...] = (), **fields) -> type[BaseModel]:
    """A response model with a record's fields (db.records), less `exclude`, plus or overriding
    `fields` (name=(type, default or Field)); built from a record with model_validate(record), which
    reads attributes (properties included), so a view never copies a record field by field."""
    hints = typing.get_type_hints(record)
    spec = {f.name: (hints[f.name], ...) for f in dataclasses.fields(record) if f.name not in exclude}
    spec.update(fields)
    model = create_model(name, __config__=ConfigDict(from_attributes=True), __doc__=doc, **spec)
    model.__module__ = "service.usecases"
    return model
