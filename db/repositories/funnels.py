"""The funnels table: verified levels c* per (policy, controller, fixed point)."""

from __future__ import annotations

from sqlalchemy import delete, func, select

from db.errors import StoreError
from db.models import Funnel, Policy, utcnow
from db.records import FunnelRecord
from db.repositories.fixed_points import COORDINATE_TOLERANCE
from db.transaction import Repository

#: The columns a verification result fills: all but the row's id, time, policy, job and robot.
FUNNEL_COLUMNS = tuple(c.key for c in Funnel.__table__.columns
                       if c.key not in ("id", "created_at", "policy_id", "job_id", "robot_id"))


class FunnelRepository(Repository):
    def upsert(self, *, policy_id: int, job_id: int | None, result: dict, robot_id: int | None = None) -> None:
        """Store one fixed point's verification; a second one for the same (policy, controller, point)
        replaces the first (a resumed or repeated job never makes a duplicate). Its robot is the policy's
        (robot_id, when given, must be it)."""
        values = {k: result[k] for k in FUNNEL_COLUMNS}

        def fn(s):
            of_policy = s.scalar(select(Policy.robot_id).where(Policy.id == policy_id))
            if of_policy is None:
                raise StoreError(f"no policy with id {policy_id}")
            if robot_id is not None and robot_id != of_policy:
                raise StoreError(f"policy {policy_id} is robot {of_policy}'s, not robot {robot_id}'s")
            stmt = self.tx.insert(Funnel).values(policy_id=policy_id, job_id=job_id, created_at=utcnow(),
                                                 robot_id=of_policy, **values)
            s.execute(stmt.on_conflict_do_update(index_elements=["policy_id", "controller", "fixed_xdot", "fixed_y"],
                                                 set_={**values, "job_id": job_id, "created_at": utcnow()}))

        self.tx.run(fn)

    def list(self, policy_id: int, *, controller: str | None = None) -> list[FunnelRecord]:
        q = select(Funnel).where(Funnel.policy_id == policy_id).order_by(Funnel.controller, Funnel.fixed_xdot,
                                                                         Funnel.fixed_y)
        if controller is not None:
            q = q.where(Funnel.controller == controller)
        return self.tx.run(lambda s: [FunnelRecord.from_orm(f) for f in s.scalars(q)])

    def levels(self, policy_id: int, controller: str = "policy") -> list[tuple[float, float, float]]:
        """(xdot, y, c*) per fixed point: what a planner composes (without the failing states)."""
        q = (select(Funnel.fixed_xdot, Funnel.fixed_y, Funnel.c_star)
             .where(Funnel.policy_id == policy_id, Funnel.controller == controller)
             .order_by(Funnel.fixed_xdot, Funnel.fixed_y))
        return self.tx.run(lambda s: [(float(a), float(b), float(c)) for a, b, c in s.execute(q)])

    def done_points(self, policy_id: int, controller: str) -> set[tuple[float, float]]:
        q = select(Funnel.fixed_xdot, Funnel.fixed_y).where(Funnel.policy_id == policy_id,
                                                            Funnel.controller == controller)
        return self.tx.run(lambda s: {(float(a), float(b)) for a, b in s.execute(q)})

    def get(self, policy_id: int, controller: str, fixed_point) -> FunnelRecord | None:
        xd, y = float(fixed_point[0]), float(fixed_point[1])
        q = select(Funnel).where(Funnel.policy_id == policy_id, Funnel.controller == controller,
                                 func.abs(Funnel.fixed_xdot - xd) <= COORDINATE_TOLERANCE,
                                 func.abs(Funnel.fixed_y - y) <= COORDINATE_TOLERANCE)
        return self.tx.run(lambda s: (lambda f: FunnelRecord.from_orm(f) if f else None)(s.scalars(q).first()))

    def count(self, policy_id: int | None = None, *, robot_id: int | None = None) -> int:
        q = select(func.count(Funnel.id))
        if robot_id is not None:
            q = q.where(Funnel.robot_id == robot_id)
        if policy_id is not None:
            q = q.where(Funnel.policy_id == policy_id)
        return self.tx.run(lambda s: int(s.scalar(q)))

    def delete(self, policy_id: int, controller: str) -> int:
        stmt = delete(Funnel).where(Funnel.policy_id == policy_id, Funnel.controller == controller)
        return self.tx.run(lambda s: s.execute(stmt).rowcount)
