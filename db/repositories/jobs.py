"""The jobs table: optimisation and training jobs, their status moves and counters."""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import timedelta
from typing import Sequence

from sqlalchemy import and_, delete, func, or_, select, update

from db import PAPER_ROBOT_ID
from db.errors import StoreError
from db.models import Job, Policy, Sample, utcnow
from db.notify import CHANGED, QUEUED, notify
from db.records import JobKind, JobRecord, JobStatus
from db.session import dumps_json
from db.transaction import Repository


@dataclass(frozen=True)
class JobCounts:
    """A job's stored counters beside what its rows say (for `hopper db check`)."""

    job_id: int
    kind: JobKind
    status: JobStatus
    n_total: int
    n_done: int
    n_infeasible: int
    rows: int
    infeasible_rows: int


def _narrowed(q, kind: JobKind | None, status: Sequence[JobStatus] | None, robot_id: int | None = None):
    if robot_id is not None:
        q = q.where(Job.robot_id == robot_id)
    if kind:
        q = q.where(Job.kind == JobKind(kind).value)
    if status:
        q = q.where(Job.status.in_([JobStatus(x).value for x in status]))
    return q


def _status_values(to_status: JobStatus, now, values: dict) -> dict:
    """A status change also stamps started_at (running) and finished_at (finished; cleared otherwise)."""
    values = {"status": to_status.value, "updated_at": now, **values}
    if to_status == JobStatus.RUNNING:
        values.setdefault("started_at", now)
    values.setdefault("finished_at", now if to_status.finished else None)
    return values


class JobRepository(Repository):
    def create(self, *, kind: JobKind, parameters: dict, n_total: int = 0,
               status: JobStatus = JobStatus.QUEUED, provenance: dict | None = None,
               robot_id: int = PAPER_ROBOT_ID) -> JobRecord:
        parameters = json.loads(dumps_json(parameters))  # the record shows what the JSON column holds

        def fn(s):
            job = Job(kind=JobKind(kind).value, status=JobStatus(status).value, parameters=parameters,
                      n_total=n_total, n_done=0, n_infeasible=0, provenance=provenance, robot_id=robot_id)
            s.add(job)
            s.flush()
            if job.status == JobStatus.QUEUED.value:
                notify(s, QUEUED, job.id)  # a runner that listens claims it now, not at its next poll
            return JobRecord.from_orm(job)

        return self.tx.run(fn, retry=False)  # an insert is not idempotent

    def get(self, job_id: int) -> JobRecord | None:
        return self._by_id(Job, job_id, JobRecord.from_orm)

    def require(self, job_id: int) -> JobRecord:
        job = self.get(job_id)
        if job is None:
            raise StoreError(f"no job with id {job_id}")
        return job

    def list(self, *, kind: JobKind | None = None, status: Sequence[JobStatus] | None = None, limit: int = 100,
             offset: int = 0, robot_id: int | None = None) -> list[JobRecord]:
        q = _narrowed(select(Job).order_by(Job.id.desc()).limit(limit).offset(offset), kind, status, robot_id)
        return self.tx.run(lambda s: [JobRecord.from_orm(j) for j in s.scalars(q)])

    def count(self, *, kind: JobKind | None = None, status: Sequence[JobStatus] | None = None,
              robot_id: int | None = None) -> int:
        q = _narrowed(select(func.count(Job.id)), kind, status, robot_id)
        return self.tx.run(lambda s: int(s.scalar(q)))

    def update(self, job_id: int, *, status: JobStatus | None = None, **fields) -> None:
        """Set fields of a job (counters, result, error). A status is set unconditionally here: use
        transition() where another process may move the job too."""
        now = utcnow()
        values = _status_values(JobStatus(status), now, fields) if status is not None else {**fields, "updated_at": now}
        self.tx.run(lambda s: self._changed(s, job_id, s.execute(update(Job).where(Job.id == job_id).values(**values)),
                                            to_status=status))

    def transition(self, job_id: int, *, from_status: Sequence[JobStatus], to_status: JobStatus, **fields) -> bool:
        """Move a job to to_status only if it is in one of from_status now (one statement, so two
        processes cannot both win); False when it was not."""
        values = _status_values(JobStatus(to_status), utcnow(), fields)
        stmt = (update(Job).where(Job.id == job_id, Job.status.in_([JobStatus(x).value for x in from_status]))
                .values(**values))
        return self.tx.run(lambda s: self._changed(s, job_id, s.execute(stmt), to_status=to_status) == 1)

    def start(self, job_id: int, **fields) -> bool:
        """A driver takes the job it was handed (queued, or running: claimed for it, or resumed); False
        when the job was cancelled (or finished) meanwhile: a cancel that lands between the claim and
        the driver's start is never overwritten."""
        return self.transition(job_id, from_status=[JobStatus.QUEUED, JobStatus.RUNNING], to_status=JobStatus.RUNNING,
                               error=None, heartbeat_at=utcnow(), **fields)

    def finish(self, job_id: int, to_status: JobStatus, **fields) -> bool:
        """A running job ends (completed, failed, cancelled by its driver); False when it is no longer
        running (cancelled from outside meanwhile: that status stands)."""
        return self.transition(job_id, from_status=[JobStatus.RUNNING], to_status=to_status, **fields)

    def claim(self, job_id: int, runner: str | None = None) -> bool:
        """Move a queued job to running, held by `runner`; False when another process got there first."""
        return self.transition(job_id, from_status=[JobStatus.QUEUED], to_status=JobStatus.RUNNING, error=None,
                               runner=runner, heartbeat_at=utcnow())

    def take_over(self, job_id: int, runner: str, *, silent_for: float) -> bool:
        """Hold a running job whose driver has said nothing (no heartbeat; before heartbeats, no
        progress) for `silent_for` seconds. One statement that also stamps the new heartbeat, so of
        two processes that saw the job silent only the first wins."""
        now = utcnow()
        before = now - timedelta(seconds=silent_for)
        silent = or_(Job.heartbeat_at < before, and_(Job.heartbeat_at.is_(None), Job.updated_at < before))
        stmt = (update(Job).where(Job.id == job_id, Job.status == JobStatus.RUNNING.value, silent)
                .values(runner=runner, heartbeat_at=now, error=None))
        return self.tx.run(lambda s: s.execute(stmt).rowcount == 1)

    def heartbeat(self, job_id: int, runner: str) -> bool:
        """The driver of a running job says it is alive; False when the job is no longer running."""
        # updated_at stays: it is the row's last change of content (progress), which a heartbeat is not. The
        # runner that claimed the job keeps its name there (its driver runs in an actor of another pid)
        stmt = (update(Job).where(Job.id == job_id, Job.status == JobStatus.RUNNING.value)
                .values(runner=func.coalesce(Job.runner, runner), heartbeat_at=utcnow(), updated_at=Job.updated_at))
        return self.tx.run(lambda s: s.execute(stmt).rowcount == 1)

    def progress(self, job_id: int, n_done: int) -> bool:
        """A running job's driver reports its progress; False when the job is no longer running
        (cancelled or deleted: the driver stops)."""
        stmt = (update(Job).where(Job.id == job_id, Job.status == JobStatus.RUNNING.value)
                .values(n_done=n_done, updated_at=utcnow()))
        return self.tx.run(lambda s: self._changed(s, job_id, s.execute(stmt)) == 1)

    def refresh_counts(self, job_id: int) -> tuple[int, int]:
        """n_done / n_infeasible recounted from the samples themselves (so they stay right under retries)."""
        def fn(s):
            done, infeasible = s.execute(
                select(func.count(Sample.id), func.count(Sample.id).filter(Sample.feasible.is_(False)))
                .where(Sample.job_id == job_id)).one()
            self._changed(s, job_id, s.execute(update(Job).where(Job.id == job_id).values(
                n_done=done, n_infeasible=infeasible, updated_at=utcnow())))
            return int(done), int(infeasible)

        return self.tx.run(fn)

    def delete(self, job_id: int, *, statuses: Sequence[JobStatus]) -> int | None:
        """Delete a job and its samples in one transaction, if its status is one of `statuses`.

        Returns the number of samples deleted, or None when the job is missing or in another status."""
        def fn(s):
            job = s.get(Job, job_id, with_for_update=self.tx.dialect == "postgresql")
            if job is None or JobStatus(job.status) not in set(map(JobStatus, statuses)):
                return None
            n = s.execute(delete(Sample).where(Sample.job_id == job_id)).rowcount
            s.execute(update(Policy).where(Policy.train_job_id == job_id).values(train_job_id=None))
            s.execute(delete(Job).where(Job.id == job_id))
            return int(n)

        return self.tx.run(fn, retry=False)

    @staticmethod
    def _changed(s, job_id: int, result, *, to_status: JobStatus | None = None) -> int:
        """Notify (Postgres, on commit) that the job's row changed, and that it was queued when it was; returns
        the statement's row count (read before the notification's statement)."""
        rowcount = result.rowcount
        if rowcount:
            notify(s, CHANGED, job_id)
            if to_status is not None and JobStatus(to_status) == JobStatus.QUEUED:
                notify(s, QUEUED, job_id)
        return rowcount

    def counts(self) -> list[JobCounts]:
        """Every job's counters beside the counts of its rows."""
        rows = (select(Sample.job_id, func.count(Sample.id).label("n"),
                       func.count(Sample.id).filter(Sample.feasible.is_(False)).label("bad"))
                .group_by(Sample.job_id).subquery())
        q = (select(Job.id, Job.kind, Job.status, Job.n_total, Job.n_done, Job.n_infeasible,
                    func.coalesce(rows.c.n, 0), func.coalesce(rows.c.bad, 0))
             .outerjoin(rows, rows.c.job_id == Job.id).order_by(Job.id))
        return self.tx.run(lambda s: [JobCounts(int(i), JobKind(k), JobStatus(st), int(t), int(d), int(f), int(n),
                                                int(b)) for i, k, st, t, d, f, n, b in s.execute(q)])
