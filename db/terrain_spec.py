"""A stored terrain (TerrainRecord) and the key of its segments's segments: the SHA-256 of their canonical JSON (floats, no spaces), so the same ground
sent twice is found again (migration 0013 writes the rule out for the terrain it holds)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from datetime import datetime

from db.record_base import Record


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
