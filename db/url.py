"""Database URLs: the two supported back ends, normalised, and shown without their password."""

from __future__ import annotations

import re

from db.errors import InvalidDatabaseURL

DEFAULT_URL = "sqlite:///hopper.db"
SUPPORTED = ("sqlite", "postgresql")
_PASSWORD = re.compile(r"(://[^/:@]*:)[^@/]*@")


def redact(url: str) -> str:
    """The URL as typed, with any password replaced by ***; for messages about URLs that did not parse."""
    return _PASSWORD.sub(r"\1***@", url)


def normalise_url(url: str):
    """A sqlalchemy URL for sqlite:///FILE or postgresql://USER@HOST[:PORT]/DB (psycopg 3 is the driver).

    InvalidDatabaseURL names the URL, without its password, and says what is accepted."""
    from sqlalchemy.engine import make_url
    from sqlalchemy.exc import ArgumentError

    text = str(url).strip()
    if text.startswith("postgres://"):  # Heroku-style spelling
        text = "postgresql://" + text[len("postgres://"):]
    try:
        parsed = make_url(text)
    except (ArgumentError, ValueError) as exc:
        raise InvalidDatabaseURL(f"malformed database URL {redact(text)!r}: {exc}; "
                                 "use sqlite:///FILE or postgresql://USER@HOST:PORT/DB") from None
    backend = parsed.get_backend_name()
    if backend not in SUPPORTED:
        raise InvalidDatabaseURL(f"unsupported database {backend!r} in {parsed.render_as_string(hide_password=True)!r}: "
                                 "use sqlite:///FILE or postgresql://USER@HOST:PORT/DB")
    if backend == "postgresql":
        if parsed.get_driver_name() not in ("psycopg", "postgresql", "psycopg2"):
            raise InvalidDatabaseURL(f"unsupported Postgres driver {parsed.drivername!r}: use postgresql://...")
        parsed = parsed.set(drivername="postgresql+psycopg")
        if not parsed.database:
            raise InvalidDatabaseURL(f"no database name in {parsed.render_as_string(hide_password=True)!r}")
    elif parsed.drivername != "sqlite":
        raise InvalidDatabaseURL(f"unsupported SQLite driver {parsed.drivername!r}: use sqlite:///FILE")
    return parsed
