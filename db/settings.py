"""Where the result store lives: --db, else HOPPER_DATABASE_URL, else sqlite:///hopper.db."""

from __future__ import annotations

import os

DEFAULT_URL = "sqlite:///hopper.db"


def database_url(explicit: str | None = None) -> str:
    url = explicit or os.environ.get("HOPPER_DATABASE_URL") or DEFAULT_URL
    # psycopg 3 is the Postgres driver; accept the bare scheme users type.
    if url.startswith("postgresql://"):
        url = "postgresql+psycopg://" + url[len("postgresql://"):]
    elif url.startswith("postgres://"):
        url = "postgresql+psycopg://" + url[len("postgres://"):]
    return url
