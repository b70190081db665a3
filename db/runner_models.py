"""The runners table (migration 0014): the job runners that are up, as each says every poll."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import DateTime, String
from sqlalchemy.orm import Mapped, mapped_column

from db.model_base import Base, utcnow


class Runner(Base):
    """A job runner (`hopper runner`, the API's thread): its name and its last beat. A row whose beat is
    older than a few polls is a runner that died without deleting it."""

    __tablename__ = "runners"

    name: Mapped[str] = mapped_column(String(200), primary_key=True)
    started_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    heartbeat_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
