"""Field types shared by the use cases' request models: each rule on an input is written here once.

Request bodies are JSON: a number field takes a JSON number only (not true, not "3"), a yes/no
field true or false only. Query and path parameters arrive as text and are parsed (Id, Limit, Offset).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BeforeValidator, Field, StrictBool, WithJsonSchema

from db.store import MAX_ID


def _json_number(v):
    if isinstance(v, (bool, str, bytes)):
        raise ValueError("must be a number")
    return v


#: A number in a request body.
Finite = Annotated[float, BeforeValidator(_json_number), Field(allow_inf_nan=False)]
Int = Annotated[int, BeforeValidator(_json_number)]
#: A yes/no field of a request body: true or false only (not 0, 1 or "yes").
Flag = StrictBool
#: An apex state (xdot m/s, y m).
Pair = tuple[Finite, Finite]
#: A row id named in a request body.
JsonId = Annotated[Int, Field(ge=1, le=MAX_ID, description="a row id")]
#: A random seed: numpy's generators take non-negative integers.
Seed = Annotated[Int, Field(ge=0, le=2**63 - 1, description="seed of the random numbers (>= 0)")]

#: A row id in a path or query: positive, and small enough for every back end (SQLite integers are 64-bit).
Id = Annotated[int, Field(ge=1, le=MAX_ID, description="a row id")]
Limit = Annotated[int, Field(ge=1, le=1000, description="rows per page")]
Offset = Annotated[int, Field(ge=0, le=MAX_ID, description="rows to skip")]


def state_in(box, min_height: float, what: str):
    """An apex state that must be a valid planning state: the JSON schema shows the box, the
    validator (the caller's) gives the message."""
    schema = {"type": "array", "minItems": 2, "maxItems": 2, "description": what, "prefixItems": [
        {"type": "number", "minimum": box.xdot[0], "maximum": box.xdot[1], "description": "apex velocity (m/s)"},
        {"type": "number", "minimum": max(box.y[0], min_height), "maximum": box.y[1],
         "exclusiveMinimum": min_height, "description": "apex height (m), above the leg length l0"}]}
    return Annotated[Pair, WithJsonSchema(schema)]
