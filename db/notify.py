"""Wake-ups between the processes of one store: Postgres' LISTEN/NOTIFY; on SQLite, a plain wait (pollers poll).

A job's writes (db/repositories/jobs.py) notify in their own transaction, so a notification arrives once the
change is visible: QUEUED when a job is queued (a runner polls at once instead of at its next poll), CHANGED
with the job's id when its row changes (progress, status: `hopper optimise` following a handed job reads it
then). A notification only says "read the row now": nobody relies on one arriving, every waiter still reads
on its own period, and a listener that loses its connection falls back to that period.
"""

from __future__ import annotations

import logging
import time

from sqlalchemy import text
from sqlalchemy.engine import Engine

log = logging.getLogger("hopper.store")

#: A job was queued (created queued, or queued again).
QUEUED = "hopper_job_queued"
#: A job's row changed; the payload is its id.
CHANGED = "hopper_job_changed"
_NOTIFY = text("SELECT pg_notify(:channel, :payload)")


def notify(session, channel: str, payload: object = "") -> None:
    """Notify `channel` when the session's transaction commits (nothing on SQLite)."""
    if session.get_bind().dialect.name == "postgresql":
        session.execute(_NOTIFY, {"channel": channel, "payload": str(payload)})


class Listener:
    """A connection of its own LISTENing on channels (Postgres); `wait` returns when one is notified or at the
    timeout. On SQLite, or when the connection cannot be had, `wait` sleeps the timeout (`listening` False)."""

    def __init__(self, engine: Engine, *channels: str):
        self._conn = None
        if engine.dialect.name != "postgresql":
            return
        try:
            cargs, cparams = engine.dialect.create_connect_args(engine.url)
            conn = engine.dialect.connect(*cargs, **cparams)
            conn.autocommit = True
            for channel in channels:
                conn.execute(f"LISTEN {channel}")  # (the module's own channel names: plain identifiers)
            self._conn = conn
        except Exception:  # the pollers' period instead
            log.warning("cannot LISTEN on the store; polling instead", exc_info=True)

    @property
    def listening(self) -> bool:
        return self._conn is not None

    def wait(self, timeout: float, payload: object | None = None) -> bool:
        """Until a notification (with this payload, when given) or `timeout` seconds; True when one came."""
        if self._conn is None:
            time.sleep(timeout)
            return False
        deadline = time.monotonic() + timeout
        want = None if payload is None else str(payload)
        try:
            while (left := deadline - time.monotonic()) > 0:
                for n in self._conn.notifies(timeout=left, stop_after=1):
                    if want is None or n.payload == want:
                        return True
            return False
        except Exception:  # the connection went (a restart): the period from now on
            log.warning("lost the store's LISTEN connection; polling instead", exc_info=True)
            self.close()
            return False

    def close(self) -> None:
        if self._conn is not None:
            try:
                self._conn.close()
            except Exception:
                pass
            self._conn = None

    def __enter__(self) -> "Listener":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
