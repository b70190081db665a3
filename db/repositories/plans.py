"""The plans table: every plan request and the answer the service gave."""

from __future__ import annotations

from sqlalchemy import func, select

from db.models import Plan
from db.records import PlanRecord
from db.transaction import Repository, valid_id


class PlanRepository(Repository):
    def add(self, *, request: dict, result: dict, policy_id: int | None) -> int:
        def fn(s):
            p = Plan(request=request, result=result, policy_id=policy_id, found=bool(result.get("found")),
                     status=str(result.get("status")), n_steps=int(result.get("n_steps", 0)))
            s.add(p)
            s.flush()
            return p.id

        return self.tx.run(fn, retry=False)

    def get(self, plan_id: int) -> PlanRecord | None:
        if not valid_id(plan_id):
            return None
        return self.tx.run(lambda s: (lambda p: PlanRecord.from_orm(p) if p else None)(s.get(Plan, plan_id)))

    def list(self, *, limit: int = 100, offset: int = 0, found: bool | None = None) -> list[PlanRecord]:
        q = select(Plan).order_by(Plan.id.desc()).limit(limit).offset(offset)
        if found is not None:
            q = q.where(Plan.found.is_(bool(found)))
        return self.tx.run(lambda s: [PlanRecord.from_orm(p) for p in s.scalars(q)])

    def count(self, *, found: bool | None = None) -> int:
        q = select(func.count(Plan.id))
        if found is not None:
            q = q.where(Plan.found.is_(bool(found)))
        return self.tx.run(lambda s: int(s.scalar(q)))
