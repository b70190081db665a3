"""A stored terrain (TerrainRecord), the key of its segments (the SHA-256 of their canonical JSON: floats, no spaces),
so the same ground sent twice is found again (migration 0013 writes the rule out for the terrain it holds), and the
filter of the rows that ran on one (on_terrain)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import or_

from db.record_base import Record


#: The terrain `flat` (migration 0013 stores it under this id); a plan or execution with no terrain_id ran on it too.
FLAT_TERRAIN_ID = 1


def on_terrain(model, terrain_id: int):
    """model's rows that ran on terrain_id (flat's include those stored without a terrain: NULL is flat)."""
    if terrain_id == FLAT_TERRAIN_ID:
        return or_(model.terrain_id == terrain_id, model.terrain_id.is_(None))
    return model.terrain_id == terrain_id


def canonical_segments(segments) -> list[list[float]]:
    return [[float(a), float(b), float(h)] for a, b, h in segments]


def segments_key(segments) -> str:
    text = json.dumps(canonical_segments(segments), separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class TerrainRecord(Record):
    """A stored terrain: its segments as given (validated before storing), its name (None: sent inline), the
    generator's kind and options when generated, and its key (segments_key)."""

    id: int
    name: str | None
    key: str
    n_segments: int
    segments: list
    kind: str | None
    options: dict | None
    description: str
    created_at: datetime
