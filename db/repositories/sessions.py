"""The revoked_sessions table: dashboard sessions logged out before their maximum age.

A session cookie is signed (service/api/sessions.py), so any worker process can check it without the
store; what only the store can tell every process is that its holder logged out. A revoked id is kept
until the session would have expired anyway, then dropped (a revocation's first write prunes)."""

from __future__ import annotations

import time

from sqlalchemy import delete, func, select

from db.models import RevokedSession
from db.transaction import Repository

_T = RevokedSession.__table__


class RevokedSessionRepository(Repository):
    def revoke(self, sid: str, *, expires_at: int, now: float | None = None) -> None:
        """Refuse session `sid` from now until `expires_at` (Unix seconds); drop the revocations that
        have expired. Revoking twice is one row."""
        now = time.time() if now is None else now

        def fn(s):
            s.execute(self.tx.insert(_T).values(sid=sid, expires_at=int(expires_at))
                      .on_conflict_do_nothing(index_elements=[_T.c.sid]))
            s.execute(delete(_T).where(_T.c.expires_at < now))

        self.tx.run(fn)  # idempotent: retried on a lost connection

    def is_revoked(self, sid: str) -> bool:
        return self.tx.run(lambda s: s.scalar(select(_T.c.sid).where(_T.c.sid == sid)) is not None)

    def count(self) -> int:
        return self.tx.run(lambda s: int(s.scalar(select(func.count()).select_from(_T))))
