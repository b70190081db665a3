"""How a row becomes a record (db.records): the ORM object's fields copied, every time made UTC-aware."""

from __future__ import annotations

from dataclasses import fields
from datetime import datetime, timezone


def aware(value: datetime | None) -> datetime | None:
    """SQLite hands back naive datetimes for DateTime(timezone=True); every time here is UTC."""
    if value is not None and value.tzinfo is None:
        return value.replace(tzinfo=timezone.utc)
    return value


def _from_orm(cls, obj, **override):
    values = {f.name: getattr(obj, f.name) for f in fields(cls) if f.name not in override}
    values.update(override)
    for k, v in values.items():
        if isinstance(v, datetime):
            values[k] = aware(v)
    return cls(**values)


class Record:
    """A row as the store hands it out: from_orm copies the ORM object's fields of the same names
    (times made UTC-aware); a record whose fields need more says so in its own from_orm."""

    @classmethod
    def from_orm(cls, obj):
        return _from_orm(cls, obj)
