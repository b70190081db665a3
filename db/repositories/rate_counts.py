"""The rate_counts table: rate limits counted once for every API worker process.

Each (bucket, client) has a row per fixed window of the limit's period; a request is let through when
the sliding window ending now holds fewer than the limit's amount: the previous window's count,
weighted by the share of it still inside the sliding window, plus the current one's (the estimate of
the `limits` library's sliding-window-counter strategy, and of Cloudflare's and nginx's). The count is
one atomic INSERT ... ON CONFLICT DO UPDATE ... RETURNING, so two processes never both take the last
place, and a request turned away is not counted (a client retrying at once is not locked out for
longer)."""

from __future__ import annotations

import time
from dataclasses import dataclass

from sqlalchemy import delete, func, select, update

from db.models import RateCount
from db.transaction import Repository

_T = RateCount.__table__
#: The longest client key stored (an IPv6 address is at most 45 characters).
CLIENT_CHARS = 64


@dataclass(frozen=True)
class Verdict:
    allowed: bool
    retry_after: float  # seconds until one more request would be let through (0 when allowed)


def window_start(now: float, period: int) -> int:
    """The start of the fixed window of `period` seconds that holds `now` (Unix seconds)."""
    return int(now // period) * period


def sliding_count(previous: int, current: int, elapsed: float, period: int) -> float:
    """Requests in the sliding window of `period` seconds that ends `elapsed` seconds into the current
    fixed window: the previous window's count weighted by the share of it still inside, plus the current's."""
    return previous * max(0.0, 1.0 - elapsed / period) + current


def wait_for_place(previous: int, current: int, elapsed: float, period: int, amount: int) -> float:
    """Seconds until sliding_count + 1 <= amount (no request counted meanwhile). Within the current window
    only the previous window's weight falls; once the current one ends, it becomes the previous."""
    if current + 1 <= amount:
        if previous == 0:
            return 0.0
        at = period * (1.0 - (amount - current - 1) / previous)  # elapsed time at which the weight is low enough
        return max(0.0, at - elapsed)
    at_next = period * (1.0 - (amount - 1) / current) if current else 0.0
    return (period - elapsed) + max(0.0, at_next)


class RateCountRepository(Repository):
    def _key(self, bucket: str, client: str):
        return (_T.c.bucket == bucket) & (_T.c.client == client[:CLIENT_CHARS])

    def hit(self, bucket: str, client: str, *, amount: int, period: int, now: float | None = None) -> Verdict:
        """Count one request of `client` in `bucket` if the sliding window has a place for it (at most
        `amount` per `period` seconds); refused requests are not counted. A new window's first request
        also drops every window no longer read (of any bucket)."""
        now = time.time() if now is None else now
        start = window_start(now, period)
        elapsed = now - start
        client = client[:CLIENT_CHARS]

        def fn(s):
            upsert = self.tx.insert(_T).values(bucket=bucket, client=client, window_start=start,
                                               expires_at=start + 2 * period, count=1)
            upsert = upsert.on_conflict_do_update(index_elements=[_T.c.bucket, _T.c.client, _T.c.window_start],
                                                  set_={"count": _T.c.count + 1}).returning(_T.c.count)
            current = int(s.execute(upsert).scalar_one())  # this request included; the row is locked until commit
            previous = int(s.scalar(select(_T.c.count).where(self._key(bucket, client),
                                                             _T.c.window_start == start - period)) or 0)
            if current == 1:
                s.execute(delete(_T).where(_T.c.expires_at < now))
            if sliding_count(previous, current, elapsed, period) <= amount:
                return Verdict(True, 0.0)
            s.execute(update(_T).where(self._key(bucket, client), _T.c.window_start == start)
                      .values(count=_T.c.count - 1))
            return Verdict(False, wait_for_place(previous, current - 1, elapsed, period, amount))

        # retried only on errors before the commit (a locked file, a refused connection): at worst one
        # request counted twice, never a place given away
        return self.tx.run(fn)

    def peek(self, bucket: str, client: str, *, amount: int, period: int, now: float | None = None) -> Verdict:
        """Whether one more request would be let through, counting nothing."""
        now = time.time() if now is None else now
        start = window_start(now, period)
        elapsed = now - start
        q = select(_T.c.window_start, _T.c.count).where(self._key(bucket, client),
                                                        _T.c.window_start.in_([start, start - period]))
        counts = dict(self.tx.run(lambda s: s.execute(q).all()))
        previous, current = int(counts.get(start - period, 0)), int(counts.get(start, 0))
        if sliding_count(previous, current + 1, elapsed, period) <= amount:
            return Verdict(True, 0.0)
        return Verdict(False, wait_for_place(previous, current, elapsed, period, amount))

    def count(self) -> int:
        """Rows held (every bucket, client and window not yet dropped)."""
        return self.tx.run(lambda s: int(s.scalar(select(func.count()).select_from(_T))))

