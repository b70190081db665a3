"""Field types shared by the use cases' request models: each rule on an input is written here once."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from db.store import MAX_ID

#: A row id: positive, and small enough for every back end (SQLite integers are 64-bit).
Id = Annotated[int, Field(ge=1, le=MAX_ID, description="a row id")]
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: An apex state (xdot m/s, y m).
Pair = tuple[Finite, Finite]
#: A random seed: numpy's generators take non-negative integers.
Seed = Annotated[int, Field(ge=0, le=2**63 - 1, description="seed of the random numbers (>= 0)")]
Limit = Annotated[int, Field(ge=1, le=1000, description="rows per page")]
Offset = Annotated[int, Field(ge=0, le=MAX_ID, description="rows to skip")]
