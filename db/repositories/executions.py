"""The executions table: Monte Carlo rollouts of stored plans, every trial kept."""

from __future__ import annotations

from sqlalchemy import func, select

from db.models import Execution
from db.records import ExecutionRecord
from db.transaction import Repository


class ExecutionRepository(Repository):
    def add(self, *, plan_id: int, policy_id: int | None, controller: str, n_trials: int, success_rate: float,
            parameters: dict, summary: dict, trials: list) -> int:
        def fn(s):
            e = Execution(plan_id=plan_id, policy_id=policy_id, controller=controller, n_trials=n_trials,
                          success_rate=success_rate, parameters=parameters, summary=summary, trials=trials)
            s.add(e)
            s.flush()
            return e.id

        return self.tx.run(fn, retry=False)

    def get(self, execution_id: int) -> ExecutionRecord | None:
        return self._by_id(Execution, execution_id, ExecutionRecord.from_orm)

    def list(self, *, plan_id: int | None = None, limit: int = 100, offset: int = 0) -> list[ExecutionRecord]:
        q = select(Execution).order_by(Execution.id.desc()).limit(limit).offset(offset)
        if plan_id is not None:
            q = q.where(Execution.plan_id == plan_id)
        return self.tx.run(lambda s: [ExecutionRecord.from_orm(e, with_trials=False) for e in s.scalars(q)])

    def count(self, *, plan_id: int | None = None) -> int:
        q = select(func.count(Execution.id))
        if plan_id is not None:
            q = q.where(Execution.plan_id == plan_id)
        return self.tx.run(lambda s: int(s.scalar(q)))
