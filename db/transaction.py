"""The one transaction helper every repository shares: a session per call, transient errors retried.

A lost or refused connection (a restarting server) or a locked SQLite file is retried for
retry_seconds when the operation is idempotent; the last one becomes a DatabaseUnavailable that
names the database without its password.
"""

from __future__ import annotations

import time
from typing import Callable, TypeVar

from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.engine import URL, Engine
from sqlalchemy.exc import DBAPIError, InterfaceError, OperationalError
from sqlalchemy.exc import TimeoutError as PoolTimeout
from sqlalchemy.orm import Session, sessionmaker

from db.errors import DatabaseBusy, DatabaseUnavailable, StoreError
from db.session import session_scope

T = TypeVar("T")
#: The largest id a query may name: ids are INTEGER columns, 32-bit on Postgres (64-bit on SQLite),
#: and a larger number in a query overflows there (a 500 before this bound).
MAX_ID = 2**31 - 1


def valid_id(row_id: int | None) -> bool:
    """An id a query may name at all (larger ones overflow Postgres' INTEGER)."""
    return row_id is not None and 0 < row_id <= MAX_ID


def transient(exc: BaseException, dialect: str) -> bool:
    """A lost or refused connection (a restarting server) or a locked SQLite file: worth another try.
    (SQLite reports "no such table" as an OperationalError too: that one is not.)"""
    if isinstance(exc, DBAPIError) and exc.connection_invalidated:
        return True
    if not isinstance(exc, (OperationalError, InterfaceError)):
        return False
    if dialect == "sqlite":
        text = str(exc).lower()
        return "locked" in text or "busy" in text
    return True


def describe(url: URL) -> str:
    """The database as anyone may be told of it: its kind and host, never the user or a file path."""
    if url.get_backend_name() == "sqlite":
        return "the SQLite database"
    return f"{url.get_backend_name()} at {url.host or 'localhost'}{f':{url.port}' if url.port else ''}"


def first_line(exc: BaseException) -> str:
    text = str(getattr(exc, "orig", None) or exc).strip()
    return text.splitlines()[0] if text else exc.__class__.__name__


class Transactor:
    """Runs functions of a session, each in one transaction, on one engine."""

    def __init__(self, engine: Engine, url: URL, *, retry_seconds: float = 0.0):
        self.engine = engine
        self.url = url
        self.dialect = engine.dialect.name
        self.retry_seconds = float(retry_seconds)
        self.retries = 0  # transient errors retried so far (a lost connection, a locked file)
        self.where = describe(url)
        self._session = sessionmaker(engine, expire_on_commit=False)

    @property
    def safe_url(self) -> str:
        return self.url.render_as_string(hide_password=True)

    def session(self):
        """A session scope for a caller that streams (it must keep it short)."""
        return session_scope(self._session)

    def run(self, fn: Callable[[Session], T], *, retry: bool = True) -> T:
        """fn(session) in one transaction; retried on transient errors when idempotent (retry=True)."""
        deadline = time.monotonic() + (self.retry_seconds if retry else 0.0)
        pause = 0.1
        while True:
            try:
                with session_scope(self._session) as s:
                    return fn(s)
            except (StoreError, ValueError):
                raise
            except Exception as exc:
                if isinstance(exc, PoolTimeout):  # every connection in use: answer now, do not queue for 30 s
                    raise DatabaseBusy(f"{self.where} is busy (every connection of the pool is in use); retry",
                                       self.failure(exc)) from exc
                if not transient(exc, self.dialect):
                    if isinstance(exc, (OperationalError, InterfaceError)):
                        raise DatabaseUnavailable(f"cannot use {self.where}", self.failure(exc)) from exc
                    raise
                if time.monotonic() + pause > deadline:
                    raise DatabaseUnavailable(f"cannot reach {self.where}", self.failure(exc)) from exc
                self.retries += 1
                time.sleep(pause)
                pause = min(2 * pause, 2.0)

    def failure(self, exc: BaseException) -> str:
        """The operator's detail of a failure: the URL without password and the driver's line."""
        return f"{self.safe_url}: {first_line(exc)}"

    def insert(self, model):
        """The dialect's INSERT (for ON CONFLICT upserts)."""
        return (postgresql.insert if self.dialect == "postgresql" else sqlite.insert)(model)


class Repository:
    """A table's queries; every one runs through the shared Transactor."""

    def __init__(self, tx: Transactor):
        self.tx = tx

    def _by_id(self, model, row_id: int, to_record: Callable):
        """The row of `model` with this id as a record, or None (also for an id no query may name)."""
        if not valid_id(row_id):
            return None
        return self.tx.run(lambda s: (lambda row: to_record(row) if row is not None else None)(s.get(model, row_id)))
