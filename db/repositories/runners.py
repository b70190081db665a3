"""The runners table: job runners say they are up (a beat per poll), `hopper optimise` asks which are."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta, timezone

from sqlalchemy import delete, select, update

from db.models import Runner, utcnow
from db.transaction import Repository


@dataclass(frozen=True)
class RunnerRecord:
    name: str
    started_at: datetime
    heartbeat_at: datetime


class RunnerRepository(Repository):
    def beat(self, name: str) -> None:
        """The runner `name` is up now: its row inserted, or its heartbeat moved."""
        now = utcnow()

        def fn(s):
            if s.execute(update(Runner).where(Runner.name == name).values(heartbeat_at=now)).rowcount == 0:
                ins = self.tx.insert(Runner).values(name=name, started_at=now, heartbeat_at=now)
                s.execute(ins.on_conflict_do_update(index_elements=["name"], set_={"heartbeat_at": now}))

        self.tx.run(fn)

    def gone(self, name: str) -> None:
        """The runner stopped: it takes no more jobs."""
        self.tx.run(lambda s: s.execute(delete(Runner).where(Runner.name == name)))

    def alive(self, *, within: float) -> list[RunnerRecord]:
        """The runners that beat in the last `within` seconds, the most recent beat first."""
        since = utcnow() - timedelta(seconds=within)
        q = select(Runner).where(Runner.heartbeat_at >= since).order_by(Runner.heartbeat_at.desc())

        def fn(s):
            out = []
            for r in s.scalars(q):
                started, beat = r.started_at, r.heartbeat_at
                if beat.tzinfo is None:  # SQLite hands times back naive; they were stored as UTC
                    started, beat = (t.replace(tzinfo=timezone.utc) for t in (started, beat))
                out.append(RunnerRecord(r.name, started, beat))
            return out

        return self.tx.run(fn)
