"""The client_holds table: the requests one client address holds at once, counted for every API worker
process (HOPPER_MAX_PER_CLIENT held per process was that cap times the worker count).

A client address has at most `cap` places (rows keyed by client and slot). A process takes a free or
expired one with one atomic INSERT ... ON CONFLICT DO UPDATE ... WHERE expired ... RETURNING, so two
processes never take the same place; it holds it under a lease that it renews while it serves the
request, and deletes it when the answer has gone. A crashed process renews nothing: its places are
free once their lease has run out."""

from __future__ import annotations

import time

from sqlalchemy import delete, func, select, update

from db.models import ClientHold
from db.transaction import Repository

_T = ClientHold.__table__
#: The longest client key stored (an IPv6 address is at most 45 characters).
CLIENT_CHARS = 64


class ClientHoldRepository(Repository):
    def take(self, client: str, *, cap: int, holder: str, lease: float, now: float | None = None) -> int | None:
        """One of `client`'s `cap` places for `holder` until now + lease: its slot, or None when all
        `cap` are held (their leases running)."""
        now = time.time() if now is None else now
        client = client[:CLIENT_CHARS]

        def fn(s):
            live = set(s.scalars(select(_T.c.slot).where(_T.c.client == client, _T.c.expires_at >= now)))
            for slot in (i for i in range(cap) if i not in live):
                take = self.tx.insert(_T).values(client=client, slot=slot, holder=holder, expires_at=now + lease)
                take = take.on_conflict_do_update(index_elements=[_T.c.client, _T.c.slot],
                                                  set_={"holder": holder, "expires_at": now + lease},
                                                  where=_T.c.expires_at < now).returning(_T.c.slot)
                if s.execute(take).scalar_one_or_none() is not None:  # else another process took it first
                    return slot
            return None

        # retried on errors before the commit; a commit whose answer was lost holds a place until its lease ends
        return self.tx.run(fn)

    def release(self, client: str, slot: int, *, holder: str) -> None:
        """The place is free (only `holder`'s: one taken over after its lease ran out is not touched)."""
        self.tx.run(lambda s: s.execute(delete(_T).where(_T.c.client == client[:CLIENT_CHARS], _T.c.slot == slot,
                                                         _T.c.holder == holder)))

    def renew(self, holder: str, *, lease: float, now: float | None = None) -> int:
        """Every place `holder` holds is held until now + lease; places whose lease ran out are dropped
        (of any holder). The number renewed."""
        now = time.time() if now is None else now

        def fn(s):
            renewed = s.execute(update(_T).where(_T.c.holder == holder).values(expires_at=now + lease)).rowcount
            s.execute(delete(_T).where(_T.c.expires_at < now))
            return int(renewed)

        return self.tx.run(fn)

    def release_all(self, holder: str) -> None:
        """A process that stops gives back whatever it still holds."""
        self.tx.run(lambda s: s.execute(delete(_T).where(_T.c.holder == holder)))

    def held(self, client: str, now: float | None = None) -> int:
        """Places `client` holds now (leases running)."""
        now = time.time() if now is None else now
        q = select(func.count()).select_from(_T).where(_T.c.client == client[:CLIENT_CHARS], _T.c.expires_at >= now)
        return self.tx.run(lambda s: int(s.scalar(q)))
