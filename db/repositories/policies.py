"""The policies table: trained checkpoints, bytes included, so a service anywhere can load one."""

from __future__ import annotations

from datetime import datetime
from typing import Iterator, Sequence

from sqlalchemy import bindparam, func, select, update

from db import PAPER_ROBOT_ID

from db.models import Policy
from db.records import PolicyRecord, aware
from db.transaction import Repository, valid_id


def _newest_valid(q):
    return q.where(Policy.valid.is_(True)).order_by(Policy.created_at.desc(), Policy.id.desc()).limit(1)


_LATEST_ID = _newest_valid(select(Policy.id))
_LATEST_ID_OF_ROBOT = _newest_valid(select(Policy.id).where(Policy.robot_id == bindparam("robot_id")))


class PolicyRepository(Repository):
    def add(self, *, checkpoint: bytes, sha256: str, meta: dict, n_rows: int, trained_on: Sequence[int],
            train_job_id: int | None = None, path: str | None = None, robot_id: int = PAPER_ROBOT_ID) -> int:
        def fn(s):
            p = Policy(checkpoint=checkpoint, sha256=sha256, meta=meta, n_rows=n_rows, trained_on=list(trained_on),
                       train_job_id=train_job_id, path=path, valid=True, robot_id=robot_id)
            s.add(p)
            s.flush()
            return p.id

        return self.tx.run(fn, retry=False)

    def set_path(self, policy_id: int, path: str) -> None:
        self.tx.run(lambda s: s.execute(update(Policy).where(Policy.id == policy_id).values(path=path)))

    def list(self, *, limit: int = 100, offset: int = 0, robot_id: int | None = None) -> list[PolicyRecord]:
        """Newest first, without the checkpoints' bytes."""
        cols = [c for c in Policy.__table__.columns if c.key != "checkpoint"]
        q = select(*cols).order_by(Policy.id.desc()).limit(limit).offset(offset)
        if robot_id is not None:
            q = q.where(Policy.robot_id == robot_id)
        return self.tx.run(lambda s: [PolicyRecord(**{k: aware(v) if isinstance(v, datetime) else v
                                                      for k, v in r._mapping.items()}) for r in s.execute(q)])

    def count(self, *, robot_id: int | None = None) -> int:
        q = select(func.count(Policy.id))
        if robot_id is not None:
            q = q.where(Policy.robot_id == robot_id)
        return self.tx.run(lambda s: int(s.scalar(q)))

    def get(self, policy_id: int | None = None, *, with_checkpoint: bool = True,
            robot_id: int | None = None) -> PolicyRecord | None:
        """A policy (with its bytes unless told otherwise); None for the latest valid one (of the robot,
        when one is given). A policy_id of another robot than robot_id is None too."""
        if policy_id is not None and not valid_id(policy_id):
            return None
        q = select(Policy).where(Policy.id == policy_id) if policy_id is not None else _newest_valid(select(Policy))
        if robot_id is not None:
            q = q.where(Policy.robot_id == robot_id)
        return self.tx.run(lambda s: (lambda p: PolicyRecord.from_orm(p, with_checkpoint=with_checkpoint) if p
                                      else None)(s.scalars(q).first()))

    def checkpoints(self) -> Iterator[tuple[int, str, bytes]]:
        """(id, sha256, bytes) of every policy, one at a time (for `hopper db check`)."""
        ids = self.tx.run(lambda s: list(s.scalars(select(Policy.id).order_by(Policy.id))))
        for pid in ids:
            row = self.tx.run(lambda s: s.execute(select(Policy.id, Policy.sha256, Policy.checkpoint)
                                                  .where(Policy.id == pid)).first())
            if row is not None:
                yield int(row[0]), row[1], bytes(row[2])

    def latest(self, *, robot_id: int | None = None, with_checkpoint: bool = True) -> PolicyRecord | None:
        """The newest valid policy (of the robot, when one is given), or None."""
        return self.get(None, with_checkpoint=with_checkpoint, robot_id=robot_id)

    def latest_id(self, *, robot_id: int | None = None) -> int | None:
        """The newest valid policy's id (of the robot, when one is given), or None."""
        # asked on every plan request: one compiled statement, on the session's connection
        if robot_id is None:
            return self.tx.run(lambda s: s.connection().execute(_LATEST_ID).scalar())
        return self.tx.run(lambda s: s.connection().execute(_LATEST_ID_OF_ROBOT, {"robot_id": robot_id}).scalar())

    def mark_invalid(self, policy_id: int) -> None:
        self.tx.run(lambda s: s.execute(update(Policy).where(Policy.id == policy_id).values(valid=False)))
