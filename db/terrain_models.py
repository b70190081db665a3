"""The terrains table (migration 0013): the ground plans and executions ran on."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import JSON, DateTime, Index, Integer, String, Text, UniqueConstraint, text
from sqlalchemy.orm import Mapped, mapped_column

from db.model_base import Base, utcnow


class Terrain(Base):
    """Ground as segments [[x_start, x_end, height], ...] (m), validated by workers/model/terrain.Terrain before
    it is stored; `key` the SHA-256 of the segments' canonical JSON (db/terrain_key.py), so an inline terrain sent
    twice, or one with a stored terrain's segments, is one row; a name for presets and named terrains (NULL
    inline); the generator's kind and options when generated. One unnamed row per key (migration 0016: two requests
    storing the same new inline terrain at once stored two); a named one may share its key."""

    __tablename__ = "terrains"
    __table_args__ = (UniqueConstraint("name", name="uq_terrains_name"),
                      Index("uq_terrains_inline_key", "key", unique=True, sqlite_where=text("name IS NULL"),
                            postgresql_where=text("name IS NULL")))

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str | None] = mapped_column(String(60), nullable=True)
    key: Mapped[str] = mapped_column(String(64), index=True)
    n_segments: Mapped[int] = mapped_column(Integer)
    segments: Mapped[list] = mapped_column(JSON)
    kind: Mapped[str | None] = mapped_column(String(16), nullable=True)  # terrain_courses.generate's kind
    options: Mapped[dict | None] = mapped_column(JSON, nullable=True)  # ... and its options (the seed among them)
    description: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
