"""Engine, migrations and the transaction scope. Only db/ opens sessions."""

from __future__ import annotations

import json
import math
import re
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Iterator

from sqlalchemy import create_engine, event
from sqlalchemy.engine import URL, Engine
from sqlalchemy.orm import Session, sessionmaker

MIGRATIONS = Path(__file__).parent / "migrations"


def _finite(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def dumps_json(obj) -> str:
    """JSON columns as both back ends take them: JSON has no NaN or infinity (Postgres refuses them,
    SQLite would store them), so a non-finite number is stored as null."""
    return json.dumps(_finite(obj), allow_nan=False, default=float)


#: How long a request waits for a free pooled connection before it is answered "busy" (503): a pool
#: held by slow readers must not turn every other request into a 30 s wait and a 500.
POOL_TIMEOUT_SECONDS = 0.5


def make_engine(url: URL, *, pool_timeout: float = POOL_TIMEOUT_SECONDS) -> Engine:
    """An engine for a normalised URL (db.url.normalise_url). Connecting happens on first use."""
    if url.get_backend_name() == "sqlite":
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30},
                               json_serializer=dumps_json, pool_timeout=pool_timeout)
        in_memory = url.database in (None, "", ":memory:")

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn, _record):
            # WAL lets the API read while a job writes; foreign keys are off by default in SQLite.
            cur = dbapi_conn.cursor()
            if not in_memory:
                cur.execute("PRAGMA journal_mode=WAL")
                # WAL's own recommendation: a commit is durable at the next checkpoint rather than fsynced
                # each time (never corrupt; a power cut can lose the last commits). Plans are logged one per
                # request, and an fsync each made the log, not the planner, what bounded the API's throughput.
                cur.execute("PRAGMA synchronous=NORMAL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA busy_timeout=30000")
            cur.close()

        return engine
    # pre_ping: a connection the server dropped (a restart) is replaced before it is used.
    return create_engine(url, pool_pre_ping=True, connect_args={"connect_timeout": 5}, json_serializer=dumps_json,
                         pool_timeout=pool_timeout)


def alembic_config(engine: Engine):
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.set_main_option("sqlalchemy.url", engine.url.render_as_string(hide_password=False).replace("%", "%%"))
    return cfg


@contextmanager
def _migrating(engine: Engine):
    """A connection in one transaction for Alembic. On SQLite, foreign keys are off while it runs (a
    REFERENCES column with a default cannot be added with them on, and a table rebuild would cascade its
    DROP to the rows pointing at it) and checked before the commit; on again before the connection goes
    back to the pool. (PRAGMA foreign_keys is a no-op inside a transaction: it is set before the first.)"""
    with engine.connect() as conn:
        sqlite = conn.dialect.name == "sqlite"
        if sqlite:
            conn.exec_driver_sql("PRAGMA foreign_keys=OFF")
            conn.commit()
        try:
            with conn.begin():
                yield conn
                if sqlite:
                    broken = conn.exec_driver_sql("PRAGMA foreign_key_check").all()
                    if broken:
                        raise RuntimeError(f"the migration left rows whose foreign keys point nowhere: {broken[:5]}")
        finally:
            if sqlite:
                conn.exec_driver_sql("PRAGMA foreign_keys=ON")
                conn.commit()


def upgrade(engine: Engine, revision: str = "head") -> None:
    """Apply the Alembic migrations up to `revision` (idempotent)."""
    from alembic import command

    cfg = alembic_config(engine)
    with _migrating(engine) as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, revision)


def downgrade(engine: Engine, revision: str) -> None:
    """Undo the Alembic migrations down to `revision` (for tests and an operator's way back)."""
    from alembic import command

    cfg = alembic_config(engine)
    with _migrating(engine) as conn:
        cfg.attributes["connection"] = conn
        command.downgrade(cfg, revision)


#: A migration file's `revision = "0016"` and `down_revision = "0015"` (or None) lines, as Alembic's own template
#: writes them.
_REVISION_LINE = re.compile(r"""^(down_revision|revision)\s*(?::[^=]*)?=\s*(None|"([^"]*)"|'([^']*)')\s*$""", re.M)


@lru_cache(maxsize=1)
def files_head() -> str | None:
    """The head revision as the migration files say it (what Alembic's ScriptDirectory finds), read without
    importing Alembic and executing every migration (0.2-0.5 s of a command's start); None when the files do
    not name exactly one head plainly, and then Alembic is asked."""
    revisions, downs = set(), set()
    for path in (MIGRATIONS / "versions").glob("*.py"):
        found = {}
        for name, value, dq, sq in _REVISION_LINE.findall(path.read_text(encoding="utf-8")):
            found.setdefault(name, None if value == "None" else (dq or sq))
        if "revision" not in found or "down_revision" not in found or not found["revision"]:
            return None  # a file in another form (a merge's tuple of down revisions, ...)
        revisions.add(found["revision"])
        if found["down_revision"] is not None:
            downs.add(found["down_revision"])
    heads = revisions - downs
    return next(iter(heads)) if len(heads) == 1 and downs <= revisions else None


#: What stamped_revision answers when the version table holds no single revision Alembic's way (several heads).
UNKNOWN = object()


def stamped_revision(engine: Engine):
    """The revision the database is stamped with (what Alembic's MigrationContext reads: its version table, None
    when there is none or it is empty), read without importing Alembic; UNKNOWN when it holds several."""
    with engine.connect() as conn:
        if not conn.dialect.has_table(conn, "alembic_version"):
            return None
        rows = conn.exec_driver_sql("SELECT version_num FROM alembic_version").scalars().all()
    return rows[0] if len(rows) == 1 else None if not rows else UNKNOWN


def current_revision(engine: Engine) -> str | None:
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as conn:
        return MigrationContext.configure(conn).get_current_revision()


def head_revision(engine: Engine) -> str:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config(engine)).get_current_head()


@contextmanager
def session_scope(factory: sessionmaker) -> Iterator[Session]:
    """One transaction: committed when the block ends, rolled back on any exception."""
    session = factory()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()
