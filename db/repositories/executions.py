"""The executions table: Monte Carlo rollouts of stored plans, every trial kept."""

from __future__ import annotations

from sqlalchemy import func, select, update
from sqlalchemy.dialects import postgresql, sqlite

from db.errors import StoreError
from db.models import Execution, Job, Plan, utcnow
from db.records import ExecutionRecord, JobStatus
from db.repositories.jobs import _status_values
from db.terrain_spec import on_terrain
from db.transaction import Repository


def _plans_robot(s, plan_id: int, robot_id: int | None) -> int:
    """The robot of an execution of plan_id: the plan's. A robot_id given must be it (rows of two robots never mix)."""
    of_plan = s.scalar(select(Plan.robot_id).where(Plan.id == plan_id))
    if of_plan is None:
        raise StoreError(f"no plan with id {plan_id}")
    if robot_id is not None and robot_id != of_plan:
        raise StoreError(f"plan {plan_id} is robot {of_plan}'s, not robot {robot_id}'s")
    return int(of_plan)


def _plans_terrain(s, plan_id: int) -> int | None:
    """The terrain an execution of plan_id runs on: the plan's (None: flat)."""
    return s.scalar(select(Plan.terrain_id).where(Plan.id == plan_id))


class ExecutionRepository(Repository):
    def add(self, *, plan_id: int, policy_id: int | None, controller: str, n_trials: int, success_rate: float,
            parameters: dict, summary: dict, trials: list, robot_id: int | None = None) -> int:
        """Store an execution of plan_id; its robot is the plan's (robot_id, when given, must be it), and so is its
        terrain (None: flat)."""
        def fn(s):
            e = Execution(plan_id=plan_id, policy_id=policy_id, controller=controller, n_trials=n_trials,
                          success_rate=success_rate, parameters=parameters, summary=summary, trials=trials,
                          robot_id=_plans_robot(s, plan_id, robot_id), terrain_id=_plans_terrain(s, plan_id))
            s.add(e)
            s.flush()
            return e.id

        return self.tx.run(fn, retry=False)

    def add_for_job(self, job_id: int, *, n_done: int, **fields) -> tuple[int, bool]:
        """Store the execution of `execute` job job_id once: keyed by the job's id (executions.job_id, unique:
        migration 0010), inserted or, when the job already has one, ignored (its driver ran again after the
        insert: a Ray task retry, a runner's take-over, a reconnect). The job's result names the execution,
        in the same transaction; the job completes if it is still running (one cancelled meanwhile stays
        cancelled, its result kept). Its robot is the plan's, which must be the job's (StoreError otherwise).
        Returns (the execution's id, whether this call completed the job)."""
        insert = postgresql.insert if self.tx.dialect == "postgresql" else sqlite.insert

        def fn(s):
            # the job's row locked first (Postgres; SQLite writes one transaction at a time): of two
            # drivers of one job, the second waits for the first one's execution
            job = s.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one_or_none()
            if job is None:
                raise StoreError(f"no job with id {job_id}")
            fields["robot_id"] = _plans_robot(s, fields["plan_id"], fields.get("robot_id", job.robot_id))
            fields["terrain_id"] = _plans_terrain(s, fields["plan_id"])
            s.execute(insert(Execution).values(job_id=job_id, created_at=utcnow(), **fields)
                      .on_conflict_do_nothing(index_elements=[Execution.job_id]))
            eid = s.scalar(select(Execution.id).where(Execution.job_id == job_id))
            result = {"execution_id": eid}
            completed = s.execute(update(Job).where(Job.id == job_id, Job.status == JobStatus.RUNNING.value)
                                  .values(**_status_values(JobStatus.COMPLETED, utcnow(),
                                                           {"n_done": n_done, "result": result}))).rowcount == 1
            if not completed and job.result != result:
                s.execute(update(Job).where(Job.id == job_id).values(result=result, updated_at=utcnow()))
            return eid, completed

        return self.tx.run(fn)  # keyed by the job: a lost connection's retry stores nothing twice

    def get(self, execution_id: int) -> ExecutionRecord | None:
        return self._by_id(Execution, execution_id, ExecutionRecord.from_orm)

    @staticmethod
    def _where(q, *, plan_id: int | None, robot_id: int | None, terrain_id: int | None):
        """The list's and the count's filters, one definition."""
        if robot_id is not None:
            q = q.where(Execution.robot_id == robot_id)
        if plan_id is not None:
            q = q.where(Execution.plan_id == plan_id)
        if terrain_id is not None:
            q = q.where(on_terrain(Execution, terrain_id))
        return q

    def list(self, *, plan_id: int | None = None, limit: int = 100, offset: int = 0,
             robot_id: int | None = None, terrain_id: int | None = None) -> list[ExecutionRecord]:
        q = self._where(select(Execution).order_by(Execution.id.desc()).limit(limit).offset(offset), plan_id=plan_id,
                        robot_id=robot_id, terrain_id=terrain_id)
        return self.tx.run(lambda s: [ExecutionRecord.from_orm(e, with_trials=False) for e in s.scalars(q)])

    def count(self, *, plan_id: int | None = None, robot_id: int | None = None, terrain_id: int | None = None) -> int:
        q = self._where(select(func.count(Execution.id)), plan_id=plan_id, robot_id=robot_id, terrain_id=terrain_id)
        return self.tx.run(lambda s: int(s.scalar(q)))
