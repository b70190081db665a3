"""The result store: keyword-only queries and idempotent upserts over db.models, typed records out.

Every write that a Ray task's result causes is an upsert keyed by (job, fixed point, ic_index),
so a retried task never makes a duplicate row, and a write retried after a lost connection
(the server restarted) cannot either. Creating the store opens nothing: migrating is the
explicit step `migrate()`, and `require_migrated()` refuses a database that is behind.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from datetime import datetime
from typing import Callable, Iterable, Iterator, Sequence, TypeVar

from sqlalchemy import delete, func, select, update
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.exc import DBAPIError, InterfaceError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

from db.errors import DatabaseUnavailable, NotMigrated, StoreError
from db.models import Execution, FixedPoint, Job, Plan, Policy, Sample, utcnow
from db.records import (SAMPLE_COLUMNS, ExecutionRecord, ExportRow, FixedPointRecord, JobKind, JobRecord, JobStatus,
                        PlanRecord, PolicyRecord, SampleRecord, aware)
from db.session import current_revision, dumps_json, head_revision, make_engine, session_scope, upgrade
from db.url import DEFAULT_URL, normalise_url

T = TypeVar("T")
#: The largest id a query may name: ids are INTEGER columns, 32-bit on Postgres (64-bit on SQLite),
#: and a larger number in a query overflows there (a 500 before this bound).
MAX_ID = 2**31 - 1
#: Coordinates and levels given in a filter match stored ones this close (a typed 1.8571428571 finds 13/7).
COORDINATE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class SampleFilter:
    """Which rows of the optimisation table: every field given narrows them (GET /samples, its CSV,
    `hopper db export` and the per-job CSV all take this one filter)."""

    job_id: int | None = None
    fixed_point_id: int | None = None
    fixed_xdot: float | None = None
    fixed_y: float | None = None
    feasible: bool | None = None
    level: float | None = None


def params_key(params: dict) -> str:
    """Canonical text of the model parameters: fixed points are shared between jobs with equal keys."""
    canonical = json.dumps({k: float(v) for k, v in sorted(params.items())}, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def _transient(exc: BaseException, dialect: str) -> bool:
    """A lost or refused connection (a restarting server) or a locked SQLite file: worth another try.
    (SQLite reports "no such table" as an OperationalError too: that one is not.)"""
    if isinstance(exc, DBAPIError) and exc.connection_invalidated:
        return True
    if not isinstance(exc, (OperationalError, InterfaceError)):
        return False
    if dialect == "sqlite":
        text = str(exc).lower()
        return "locked" in text or "busy" in text
    return True


def _first_line(exc: BaseException) -> str:
    text = str(getattr(exc, "orig", None) or exc).strip()
    return text.splitlines()[0] if text else exc.__class__.__name__


@dataclass(frozen=True)
class FixedPointSummary:
    """One fixed point of one job: initial conditions, feasible ones, mean MCOT of those, solver time."""

    fixed_point_id: int
    xdot: float
    y: float
    theta_star: float
    n: int
    n_feasible: int
    mean_mcot: float | None
    solve_time: float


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


@dataclass(frozen=True)
class StoreStats:
    url: str
    dialect: str
    revision: str | None
    jobs: int
    fixed_points: int
    samples: int
    feasible_samples: int
    policies: int
    plans: int
    executions: int
    jobs_by_status: dict[str, int]


class Store:
    def __init__(self, url: str | None = None, *, retry_seconds: float = 0.0):
        """A store on `url` (default sqlite:///hopper.db). Nothing is opened until the first query.

        retry_seconds: how long idempotent operations keep retrying a lost connection."""
        self.url = normalise_url(url or DEFAULT_URL)
        self.engine = make_engine(self.url)
        self._session = sessionmaker(self.engine, expire_on_commit=False)
        self.dialect = self.engine.dialect.name
        self.retry_seconds = float(retry_seconds)
        self.retries = 0  # transient errors retried so far (a lost connection, a locked file)

    @property
    def safe_url(self) -> str:
        return self.url.render_as_string(hide_password=True)

    def close(self) -> None:
        self.engine.dispose()

    # ------------------------------------------------------------------ transactions
    def _tx(self, fn: Callable[[Session], T], *, retry: bool = True) -> T:
        """Run fn(session) in one transaction. Transient connection errors are retried for
        retry_seconds when the operation is idempotent (retry=True); the last one becomes a
        DatabaseUnavailable naming the URL."""
        deadline = time.monotonic() + (self.retry_seconds if retry else 0.0)
        pause = 0.1
        while True:
            try:
                with session_scope(self._session) as s:
                    return fn(s)
            except (StoreError, ValueError):
                raise
            except Exception as exc:
                if not _transient(exc, self.dialect):
                    if isinstance(exc, (OperationalError, InterfaceError)):
                        raise DatabaseUnavailable(f"cannot use the database {self.safe_url}: {_first_line(exc)}") from exc
                    raise
                if time.monotonic() + pause > deadline:
                    raise DatabaseUnavailable(f"cannot reach the database {self.safe_url}: {_first_line(exc)}") from exc
                self.retries += 1
                time.sleep(pause)
                pause = min(2 * pause, 2.0)

    def _insert(self, model):
        return (postgresql.insert if self.dialect == "postgresql" else sqlite.insert)(model)

    # ------------------------------------------------------------------ schema
    def migrate(self) -> str:
        """Apply the Alembic migrations (idempotent); returns the revision now current."""
        try:
            upgrade(self.engine)
            return current_revision(self.engine)
        except Exception as exc:
            raise DatabaseUnavailable(f"cannot migrate the database {self.safe_url}: {_first_line(exc)}") from exc

    def revision(self) -> str | None:
        try:
            return current_revision(self.engine)
        except Exception as exc:
            raise DatabaseUnavailable(f"cannot open the database {self.safe_url}: {_first_line(exc)}") from exc

    def require_migrated(self) -> None:
        """NotMigrated (with the command to run) unless the schema is at the head revision."""
        if self.revision() != head_revision(self.engine):
            raise NotMigrated(f"the database {self.safe_url} is not migrated: run `hopper db upgrade --db URL`")

    # ------------------------------------------------------------------ jobs
    def create_job(self, *, kind: JobKind, parameters: dict, n_total: int = 0,
                   status: JobStatus = JobStatus.QUEUED) -> JobRecord:
        parameters = json.loads(dumps_json(parameters))  # the record shows what the JSON column holds

        def fn(s):
            job = Job(kind=JobKind(kind).value, status=JobStatus(status).value, parameters=parameters,
                      n_total=n_total, n_done=0, n_infeasible=0)
            s.add(job)
            s.flush()
            return JobRecord.from_orm(job)

        return self._tx(fn, retry=False)  # an insert is not idempotent

    def get_job(self, job_id: int) -> JobRecord | None:
        if not 0 < job_id <= MAX_ID:
            return None

        def fn(s):
            job = s.get(Job, job_id)
            return JobRecord.from_orm(job) if job else None

        return self._tx(fn)

    def require_job(self, job_id: int) -> JobRecord:
        job = self.get_job(job_id)
        if job is None:
            raise StoreError(f"no job with id {job_id}")
        return job

    def list_jobs(self, *, kind: JobKind | None = None, status: Sequence[JobStatus] | None = None, limit: int = 100,
                  offset: int = 0) -> list[JobRecord]:
        q = select(Job).order_by(Job.id.desc()).limit(limit).offset(offset)
        if kind:
            q = q.where(Job.kind == JobKind(kind).value)
        if status:
            q = q.where(Job.status.in_([JobStatus(x).value for x in status]))
        return self._tx(lambda s: [JobRecord.from_orm(j) for j in s.scalars(q)])

    def count_jobs(self, *, kind: JobKind | None = None, status: Sequence[JobStatus] | None = None) -> int:
        q = select(func.count(Job.id))
        if kind:
            q = q.where(Job.kind == JobKind(kind).value)
        if status:
            q = q.where(Job.status.in_([JobStatus(x).value for x in status]))
        return self._tx(lambda s: int(s.scalar(q)))

    def update_job(self, job_id: int, *, status: JobStatus | None = None, **fields) -> None:
        """Set fields of a job; a status change also stamps started_at / finished_at."""
        now = utcnow()
        if status is not None:
            status = JobStatus(status)
            fields["status"] = status.value
            if status == JobStatus.RUNNING:
                fields.setdefault("started_at", now)
            if status.finished:
                fields.setdefault("finished_at", now)
            else:
                fields.setdefault("finished_at", None)
        fields["updated_at"] = now
        self._tx(lambda s: s.execute(update(Job).where(Job.id == job_id).values(**fields)))

    def transition_job(self, job_id: int, *, from_status: Sequence[JobStatus], to_status: JobStatus,
                       **fields) -> bool:
        """Move a job to to_status only if it is in one of from_status now (one statement, so two
        processes cannot both win); False when it was not."""
        now = utcnow()
        to_status = JobStatus(to_status)
        values = {"status": to_status.value, "updated_at": now, **fields}
        if to_status == JobStatus.RUNNING:
            values.setdefault("started_at", now)
        values.setdefault("finished_at", now if to_status.finished else None)
        stmt = (update(Job).where(Job.id == job_id, Job.status.in_([JobStatus(x).value for x in from_status]))
                .values(**values))
        return self._tx(lambda s: s.execute(stmt).rowcount == 1)

    def claim_job(self, job_id: int) -> bool:
        """Move a queued job to running; False when another process got there first."""
        return self.transition_job(job_id, from_status=[JobStatus.QUEUED], to_status=JobStatus.RUNNING, error=None)

    def refresh_job_counts(self, job_id: int) -> tuple[int, int]:
        """n_done / n_infeasible recounted from the samples themselves (so they stay right under retries)."""
        def fn(s):
            done, infeasible = s.execute(
                select(func.count(Sample.id), func.count(Sample.id).filter(Sample.feasible.is_(False)))
                .where(Sample.job_id == job_id)).one()
            s.execute(update(Job).where(Job.id == job_id).values(n_done=done, n_infeasible=infeasible, updated_at=utcnow()))
            return int(done), int(infeasible)

        return self._tx(fn)

    def delete_job(self, job_id: int, *, statuses: Sequence[JobStatus]) -> int | None:
        """Delete a job and its samples in one transaction, if its status is one of `statuses`.

        Returns the number of samples deleted, or None when the job is missing or in another status."""
        def fn(s):
            job = s.get(Job, job_id, with_for_update=self.dialect == "postgresql")
            if job is None or JobStatus(job.status) not in set(map(JobStatus, statuses)):
                return None
            n = s.execute(delete(Sample).where(Sample.job_id == job_id)).rowcount
            s.execute(update(Policy).where(Policy.train_job_id == job_id).values(train_job_id=None))
            s.execute(delete(Job).where(Job.id == job_id))
            return int(n)

        return self._tx(fn, retry=False)

    def job_counts(self) -> list[JobCounts]:
        """Every job's counters beside the counts of its rows."""
        rows = (select(Sample.job_id, func.count(Sample.id).label("n"),
                       func.count(Sample.id).filter(Sample.feasible.is_(False)).label("bad"))
                .group_by(Sample.job_id).subquery())
        q = (select(Job.id, Job.kind, Job.status, Job.n_total, Job.n_done, Job.n_infeasible,
                    func.coalesce(rows.c.n, 0), func.coalesce(rows.c.bad, 0))
             .outerjoin(rows, rows.c.job_id == Job.id).order_by(Job.id))
        return self._tx(lambda s: [JobCounts(int(i), JobKind(k), JobStatus(st), int(t), int(d), int(f), int(n), int(b))
                                   for i, k, st, t, d, f, n, b in s.execute(q)])

    def orphan_samples(self) -> int:
        """Samples whose job or fixed point is missing (impossible with foreign keys on; checked anyway)."""
        q = (select(func.count(Sample.id)).outerjoin(Job, Job.id == Sample.job_id)
             .outerjoin(FixedPoint, FixedPoint.id == Sample.fixed_point_id)
             .where((Job.id.is_(None)) | (FixedPoint.id.is_(None))))
        return self._tx(lambda s: int(s.scalar(q)))

    # ------------------------------------------------------------------ fixed points
    def upsert_fixed_point(self, *, xdot: float, y: float, theta_star: float, cycle_mcot: float, params: dict) -> int:
        key = params_key(params)
        stmt = self._insert(FixedPoint).values(xdot=xdot, y=y, theta_star=theta_star, cycle_mcot=cycle_mcot,
                                               params_key=key, params=params, created_at=utcnow())
        stmt = stmt.on_conflict_do_update(index_elements=["xdot", "y", "params_key"],
                                          set_={"theta_star": theta_star, "cycle_mcot": cycle_mcot})

        def fn(s):
            s.execute(stmt)
            return s.scalar(select(FixedPoint.id).where(FixedPoint.xdot == xdot, FixedPoint.y == y,
                                                        FixedPoint.params_key == key))

        return self._tx(fn)

    def fixed_points(self, *, job_id: int | None = None, xdot: float | None = None, y: float | None = None,
                     limit: int | None = None, offset: int = 0) -> list[FixedPointRecord]:
        q = select(FixedPoint).order_by(FixedPoint.xdot, FixedPoint.y, FixedPoint.id).offset(offset)
        if limit is not None:
            q = q.limit(limit)
        if job_id is not None:
            q = q.where(FixedPoint.id.in_(select(Sample.fixed_point_id).where(Sample.job_id == job_id)))
        if xdot is not None:
            q = q.where(func.abs(FixedPoint.xdot - xdot) <= COORDINATE_TOLERANCE)
        if y is not None:
            q = q.where(func.abs(FixedPoint.y - y) <= COORDINATE_TOLERANCE)
        return self._tx(lambda s: [FixedPointRecord.from_orm(f) for f in s.scalars(q)])

    def get_fixed_point(self, fixed_point_id: int) -> FixedPointRecord | None:
        if not 0 < fixed_point_id <= MAX_ID:
            return None
        return self._tx(lambda s: (lambda f: FixedPointRecord.from_orm(f) if f else None)(s.get(FixedPoint, fixed_point_id)))

    # ------------------------------------------------------------------ samples
    def upsert_samples(self, *, job_id: int, fixed_point_id: int, rows: Iterable[dict]) -> int:
        """Insert or replace rows keyed by (job, fixed point, ic_index); returns how many were written."""
        now = utcnow()
        values = [{**{c: r.get(c) for c in SAMPLE_COLUMNS}, "job_id": job_id, "fixed_point_id": fixed_point_id,
                   "created_at": now} for r in rows]
        if not values:
            return 0

        def fn(s):
            for i in range(0, len(values), 400):  # SQLite caps bound parameters per statement
                stmt = self._insert(Sample).values(values[i:i + 400])
                stmt = stmt.on_conflict_do_update(
                    index_elements=["job_id", "fixed_point_id", "ic_index"],
                    set_={c: getattr(stmt.excluded, c) for c in SAMPLE_COLUMNS if c != "ic_index"})
                s.execute(stmt)
            return len(values)

        return self._tx(fn)

    def done_keys(self, *, job_id: int) -> set[tuple[int, int]]:
        q = select(Sample.fixed_point_id, Sample.ic_index).where(Sample.job_id == job_id)
        return self._tx(lambda s: {(fp, ic) for fp, ic in s.execute(q)})

    @staticmethod
    def _filtered(q, f: SampleFilter):
        """The query (which joins FixedPoint) narrowed to the rows the filter names."""
        if f.job_id is not None:
            q = q.where(Sample.job_id == f.job_id)
        if f.fixed_point_id is not None:
            q = q.where(Sample.fixed_point_id == f.fixed_point_id)
        if f.fixed_xdot is not None:  # coordinates as typed or as stored: equal to 1e-9
            q = q.where(func.abs(FixedPoint.xdot - f.fixed_xdot) <= COORDINATE_TOLERANCE)
        if f.fixed_y is not None:
            q = q.where(func.abs(FixedPoint.y - f.fixed_y) <= COORDINATE_TOLERANCE)
        if f.feasible is not None:
            q = q.where(Sample.feasible.is_(bool(f.feasible)))
        if f.level is not None:
            q = q.where(func.abs(Sample.level - f.level) <= COORDINATE_TOLERANCE)
        return q

    def samples(self, where: SampleFilter | None = None, *, limit: int = 100, offset: int = 0,
                **fields) -> list[SampleRecord]:
        """A page of rows, each with its fixed point's coordinates; `where` or SampleFilter's fields."""
        q = select(Sample, FixedPoint.xdot, FixedPoint.y).join(FixedPoint, FixedPoint.id == Sample.fixed_point_id)
        q = self._filtered(q, where or SampleFilter(**fields))
        q = q.order_by(Sample.job_id, Sample.fixed_point_id, Sample.ic_index).limit(limit).offset(offset)
        return self._tx(lambda s: [SampleRecord.from_orm(r, fixed_xdot=x, fixed_y=y) for r, x, y in s.execute(q)])

    def count_samples(self, where: SampleFilter | None = None, **fields) -> int:
        q = select(func.count(Sample.id)).join(FixedPoint, FixedPoint.id == Sample.fixed_point_id)
        return self._tx(lambda s: int(s.scalar(self._filtered(q, where or SampleFilter(**fields)))))

    def export_rows(self, where: SampleFilter | None = None, **fields) -> Iterator[ExportRow]:
        """Samples joined with their fixed point, in ExportRow order (streamed)."""
        cols = [Sample.job_id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star] + \
               [getattr(Sample, c) for c in SAMPLE_COLUMNS]
        q = self._filtered(select(*cols).join(FixedPoint, FixedPoint.id == Sample.fixed_point_id),
                           where or SampleFilter(**fields))
        q = q.order_by(Sample.job_id, FixedPoint.xdot, FixedPoint.y, Sample.ic_index)
        with session_scope(self._session) as s:
            for row in s.execute(q):
                yield ExportRow(*row)

    def job_summary(self, *, job_id: int) -> list[FixedPointSummary]:
        """Per fixed point of the job: initial conditions, feasible share, mean MCOT, solver time."""
        q = (select(FixedPoint.id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star, func.count(Sample.id),
                    func.count(Sample.id).filter(Sample.feasible.is_(True)),
                    func.avg(Sample.step_mcot).filter(Sample.feasible.is_(True)), func.sum(Sample.solve_time))
             .join(FixedPoint, FixedPoint.id == Sample.fixed_point_id).where(Sample.job_id == job_id)
             .group_by(FixedPoint.id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star)
             .order_by(FixedPoint.xdot, FixedPoint.y))
        return self._tx(lambda s: [
            FixedPointSummary(int(i), x, y, th, int(n), int(nf), float(m) if m is not None else None, float(t or 0.0))
            for i, x, y, th, n, nf, m, t in s.execute(q)])

    def stats(self) -> StoreStats:
        def fn(s):
            counts = {name: int(s.scalar(select(func.count()).select_from(model)))
                      for name, model in (("jobs", Job), ("fixed_points", FixedPoint), ("samples", Sample),
                                          ("policies", Policy), ("plans", Plan), ("executions", Execution))}
            feasible = int(s.scalar(select(func.count(Sample.id)).where(Sample.feasible.is_(True))))
            by_status = {st: int(n) for st, n in s.execute(select(Job.status, func.count(Job.id)).group_by(Job.status))}
            return counts, feasible, by_status

        counts, feasible, by_status = self._tx(fn)
        return StoreStats(url=self.safe_url, dialect=self.dialect, revision=self.revision(), **counts,
                          feasible_samples=feasible, jobs_by_status=by_status)

    # ------------------------------------------------------------------ policies
    def add_policy(self, *, checkpoint: bytes, sha256: str, meta: dict, n_rows: int, trained_on: Sequence[int],
                   train_job_id: int | None = None, path: str | None = None) -> int:
        def fn(s):
            p = Policy(checkpoint=checkpoint, sha256=sha256, meta=meta, n_rows=n_rows, trained_on=list(trained_on),
                       train_job_id=train_job_id, path=path, valid=True)
            s.add(p)
            s.flush()
            return p.id

        return self._tx(fn, retry=False)

    def set_policy_path(self, policy_id: int, path: str) -> None:
        self._tx(lambda s: s.execute(update(Policy).where(Policy.id == policy_id).values(path=path)))

    def list_policies(self, *, limit: int = 100, offset: int = 0) -> list[PolicyRecord]:
        cols = [c for c in Policy.__table__.columns if c.key != "checkpoint"]
        q = select(*cols).order_by(Policy.id.desc()).limit(limit).offset(offset)
        return self._tx(lambda s: [PolicyRecord(**{k: aware(v) if isinstance(v, datetime) else v
                                                    for k, v in r._mapping.items()}) for r in s.execute(q)])

    def get_policy(self, policy_id: int | None = None, *, with_checkpoint: bool = True) -> PolicyRecord | None:
        """A policy (with its bytes unless told otherwise); None for the latest valid one."""
        if policy_id is not None and not 0 < policy_id <= MAX_ID:
            return None
        q = select(Policy)
        q = q.where(Policy.id == policy_id) if policy_id is not None else \
            q.where(Policy.valid.is_(True)).order_by(Policy.created_at.desc(), Policy.id.desc()).limit(1)
        return self._tx(lambda s: (lambda p: PolicyRecord.from_orm(p, with_checkpoint=with_checkpoint) if p else None)(
            s.scalars(q).first()))

    def policy_checkpoints(self) -> Iterator[tuple[int, str, bytes]]:
        """(id, sha256, bytes) of every policy, one at a time (for `hopper db check`)."""
        ids = self._tx(lambda s: list(s.scalars(select(Policy.id).order_by(Policy.id))))
        for pid in ids:
            row = self._tx(lambda s: s.execute(select(Policy.id, Policy.sha256, Policy.checkpoint)
                                               .where(Policy.id == pid)).first())
            if row is not None:
                yield int(row[0]), row[1], bytes(row[2])

    def latest_policy_id(self) -> int | None:
        q = (select(Policy.id).where(Policy.valid.is_(True)).order_by(Policy.created_at.desc(), Policy.id.desc())
             .limit(1))
        return self._tx(lambda s: s.scalar(q))

    def mark_policy_invalid(self, policy_id: int) -> None:
        self._tx(lambda s: s.execute(update(Policy).where(Policy.id == policy_id).values(valid=False)))

    # ------------------------------------------------------------------ plans
    def add_plan(self, *, request: dict, result: dict, policy_id: int | None) -> int:
        def fn(s):
            p = Plan(request=request, result=result, policy_id=policy_id, found=bool(result.get("found")),
                     status=str(result.get("status")), n_steps=int(result.get("n_steps", 0)))
            s.add(p)
            s.flush()
            return p.id

        return self._tx(fn, retry=False)

    def get_plan(self, plan_id: int) -> PlanRecord | None:
        if not 0 < plan_id <= MAX_ID:
            return None
        return self._tx(lambda s: (lambda p: PlanRecord.from_orm(p) if p else None)(s.get(Plan, plan_id)))

    def list_plans(self, *, limit: int = 100, offset: int = 0, found: bool | None = None) -> list[PlanRecord]:
        q = select(Plan).order_by(Plan.id.desc()).limit(limit).offset(offset)
        if found is not None:
            q = q.where(Plan.found.is_(bool(found)))
        return self._tx(lambda s: [PlanRecord.from_orm(p) for p in s.scalars(q)])

    def count_plans(self, *, found: bool | None = None) -> int:
        q = select(func.count(Plan.id))
        if found is not None:
            q = q.where(Plan.found.is_(bool(found)))
        return self._tx(lambda s: int(s.scalar(q)))

    # ------------------------------------------------------------------ executions
    def add_execution(self, *, plan_id: int, policy_id: int | None, controller: str, n_trials: int,
                      success_rate: float, parameters: dict, summary: dict, trials: list) -> int:
        def fn(s):
            e = Execution(plan_id=plan_id, policy_id=policy_id, controller=controller, n_trials=n_trials,
                          success_rate=success_rate, parameters=parameters, summary=summary, trials=trials)
            s.add(e)
            s.flush()
            return e.id

        return self._tx(fn, retry=False)

    def get_execution(self, execution_id: int) -> ExecutionRecord | None:
        if not 0 < execution_id <= MAX_ID:
            return None
        return self._tx(lambda s: (lambda e: ExecutionRecord.from_orm(e) if e else None)(s.get(Execution, execution_id)))

    def list_executions(self, *, plan_id: int | None = None, limit: int = 100, offset: int = 0) -> list[ExecutionRecord]:
        q = select(Execution).order_by(Execution.id.desc()).limit(limit).offset(offset)
        if plan_id is not None:
            q = q.where(Execution.plan_id == plan_id)
        return self._tx(lambda s: [ExecutionRecord.from_orm(e) for e in s.scalars(q)])

    def count_executions(self, *, plan_id: int | None = None) -> int:
        q = select(func.count(Execution.id))
        if plan_id is not None:
            q = q.where(Execution.plan_id == plan_id)
        return self._tx(lambda s: int(s.scalar(q)))
