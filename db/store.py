"""The result store: keyword-only queries and idempotent upserts over db.models.

Every write that a Ray task's result causes is an upsert keyed by (job, fixed point,
ic_index), so a retried task never makes a duplicate row.
"""

from __future__ import annotations

import hashlib
import json
from datetime import datetime
from typing import Any, Iterable, Iterator, Sequence

from sqlalchemy import delete, func, select, update
from sqlalchemy.dialects import postgresql, sqlite
from sqlalchemy.orm import sessionmaker

from db.models import FixedPoint, Job, Plan, Policy, Sample, utcnow
from db.session import current_revision, head_revision, make_engine, session_scope, upgrade
from db.settings import database_url

JOB_STATUSES = ("queued", "running", "completed", "failed", "cancelled")
SAMPLE_COLUMNS = ("ic_index", "level", "angle_index", "xdot", "y", "theta", "p_c", "p_r", "next_xdot", "next_y",
                  "v_k", "v_next", "mcot", "feasible", "status", "message", "nit", "nfev", "solve_time", "worker")
EXPORT_COLUMNS = ("job_id", "fixed_xdot", "fixed_y", "theta_star") + SAMPLE_COLUMNS


class StoreError(RuntimeError):
    """The store cannot serve the request (not migrated, unknown id, ...); the message says what to do."""


def params_key(params: dict) -> str:
    """Canonical text of the model parameters: fixed points are shared between jobs with equal keys."""
    canonical = json.dumps({k: float(v) for k, v in sorted(params.items())}, separators=(",", ":"))
    return hashlib.sha256(canonical.encode()).hexdigest()


def _row(obj) -> dict[str, Any]:
    return {c.key: getattr(obj, c.key) for c in obj.__table__.columns}


class Store:
    def __init__(self, url: str | None = None, *, migrate: bool | None = None):
        self.url = database_url(url)
        self.engine = make_engine(self.url)
        self._session = sessionmaker(self.engine, expire_on_commit=False)
        self.dialect = self.engine.dialect.name
        if migrate is None:
            migrate = self.dialect == "sqlite"  # the embedded database is migrated on first use
        try:
            if migrate:
                upgrade(self.engine)
            elif current_revision(self.engine) != head_revision(self.engine):
                raise StoreError(f"the database {self.safe_url} is not migrated: run `hopper db upgrade --db URL`")
        except StoreError:
            raise
        except Exception as exc:  # connection refused, bad URL, ...
            raise StoreError(f"cannot open the database {self.safe_url}: {exc.__class__.__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else ''}") from exc

    @property
    def safe_url(self) -> str:
        return self.engine.url.render_as_string(hide_password=True)

    def close(self) -> None:
        self.engine.dispose()

    def session(self):
        return session_scope(self._session)

    def _insert(self, model):
        return (postgresql.insert if self.dialect == "postgresql" else sqlite.insert)(model)

    # ------------------------------------------------------------------ jobs
    def create_job(self, *, kind: str, parameters: dict, n_total: int = 0, status: str = "queued") -> dict:
        with self.session() as s:
            job = Job(kind=kind, status=status, parameters=parameters, n_total=n_total, n_done=0, n_failed=0)
            s.add(job)
            s.flush()
            return _row(job)

    def get_job(self, job_id: int) -> dict | None:
        with self.session() as s:
            job = s.get(Job, job_id)
            return _row(job) if job else None

    def require_job(self, job_id: int) -> dict:
        job = self.get_job(job_id)
        if job is None:
            raise StoreError(f"no job with id {job_id}")
        return job

    def list_jobs(self, *, kind: str | None = None, status: Sequence[str] | None = None, limit: int = 100) -> list[dict]:
        q = select(Job).order_by(Job.id.desc()).limit(limit)
        if kind:
            q = q.where(Job.kind == kind)
        if status:
            q = q.where(Job.status.in_(list(status)))
        with self.session() as s:
            return [_row(j) for j in s.scalars(q)]

    def update_job(self, job_id: int, **fields) -> None:
        if "status" in fields and fields["status"] not in JOB_STATUSES:
            raise ValueError(f"unknown job status {fields['status']!r}")
        now = utcnow()
        if fields.get("status") == "running":
            fields.setdefault("started_at", now)
        if fields.get("status") in ("completed", "failed", "cancelled"):
            fields.setdefault("finished_at", now)
        fields["updated_at"] = now
        with self.session() as s:
            s.execute(update(Job).where(Job.id == job_id).values(**fields))

    def claim_job(self, job_id: int) -> bool:
        """Move a queued job to running; False when another process got there first."""
        with self.session() as s:
            res = s.execute(update(Job).where(Job.id == job_id, Job.status == "queued")
                            .values(status="running", started_at=utcnow(), updated_at=utcnow()))
            return res.rowcount == 1

    def refresh_job_counts(self, job_id: int) -> tuple[int, int]:
        """n_done / n_failed recounted from the samples themselves (so they stay right under retries)."""
        with self.session() as s:
            done, infeasible = s.execute(
                select(func.count(Sample.id), func.count(Sample.id).filter(Sample.feasible.is_(False)))
                .where(Sample.job_id == job_id)).one()
            s.execute(update(Job).where(Job.id == job_id).values(n_done=done, n_failed=infeasible, updated_at=utcnow()))
            return int(done), int(infeasible)

    # ------------------------------------------------------------------ fixed points
    def upsert_fixed_point(self, *, xdot: float, y: float, theta_star: float, mcot: float, params: dict) -> int:
        key = params_key(params)
        stmt = self._insert(FixedPoint).values(xdot=xdot, y=y, theta_star=theta_star, mcot=mcot, params_key=key,
                                               params=params, created_at=utcnow())
        stmt = stmt.on_conflict_do_update(index_elements=["xdot", "y", "params_key"],
                                          set_={"theta_star": theta_star, "mcot": mcot})
        with self.session() as s:
            s.execute(stmt)
            return s.scalar(select(FixedPoint.id).where(FixedPoint.xdot == xdot, FixedPoint.y == y,
                                                        FixedPoint.params_key == key))

    def fixed_points(self, *, job_id: int | None = None) -> list[dict]:
        q = select(FixedPoint).order_by(FixedPoint.xdot, FixedPoint.y)
        if job_id is not None:
            q = q.where(FixedPoint.id.in_(select(Sample.fixed_point_id).where(Sample.job_id == job_id)))
        with self.session() as s:
            return [_row(f) for f in s.scalars(q)]

    # ------------------------------------------------------------------ samples
    def upsert_samples(self, *, job_id: int, fixed_point_id: int, rows: Iterable[dict]) -> int:
        """Insert or replace rows keyed by (job, fixed point, ic_index); returns how many were written."""
        now = utcnow()
        values = [{**{c: r.get(c) for c in SAMPLE_COLUMNS}, "job_id": job_id, "fixed_point_id": fixed_point_id,
                   "created_at": now} for r in rows]
        if not values:
            return 0
        with self.session() as s:
            for i in range(0, len(values), 400):  # SQLite caps bound parameters per statement
                stmt = self._insert(Sample).values(values[i:i + 400])
                stmt = stmt.on_conflict_do_update(
                    index_elements=["job_id", "fixed_point_id", "ic_index"],
                    set_={c: getattr(stmt.excluded, c) for c in SAMPLE_COLUMNS if c != "ic_index"})
                s.execute(stmt)
        return len(values)

    def done_keys(self, *, job_id: int) -> set[tuple[int, int]]:
        with self.session() as s:
            return {(fp, ic) for fp, ic in s.execute(select(Sample.fixed_point_id, Sample.ic_index)
                                                     .where(Sample.job_id == job_id))}

    def _sample_query(self, q, job_id, fixed_point_id, feasible):
        if job_id is not None:
            q = q.where(Sample.job_id == job_id)
        if fixed_point_id is not None:
            q = q.where(Sample.fixed_point_id == fixed_point_id)
        if feasible is not None:
            q = q.where(Sample.feasible.is_(bool(feasible)))
        return q

    def samples(self, *, job_id: int | None = None, fixed_point_id: int | None = None, feasible: bool | None = None,
                limit: int = 100, offset: int = 0) -> list[dict]:
        q = self._sample_query(select(Sample), job_id, fixed_point_id, feasible)
        q = q.order_by(Sample.job_id, Sample.fixed_point_id, Sample.ic_index).limit(limit).offset(offset)
        with self.session() as s:
            return [_row(r) for r in s.scalars(q)]

    def count_samples(self, *, job_id: int | None = None, fixed_point_id: int | None = None,
                      feasible: bool | None = None) -> int:
        q = self._sample_query(select(func.count(Sample.id)), job_id, fixed_point_id, feasible)
        with self.session() as s:
            return int(s.scalar(q))

    def export_rows(self, *, job_id: int | None = None, feasible: bool | None = None) -> Iterator[tuple]:
        """Samples joined with their fixed point, in EXPORT_COLUMNS order."""
        cols = [Sample.job_id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star] + \
               [getattr(Sample, c) for c in SAMPLE_COLUMNS]
        q = self._sample_query(select(*cols).join(FixedPoint, FixedPoint.id == Sample.fixed_point_id),
                               job_id, None, feasible)
        q = q.order_by(Sample.job_id, FixedPoint.xdot, FixedPoint.y, Sample.ic_index)
        with self.session() as s:
            yield from s.execute(q)

    def job_summary(self, *, job_id: int) -> list[dict]:
        """Per fixed point: initial conditions, feasible share, mean MCOT of the feasible rows, solver time."""
        q = (select(FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star, func.count(Sample.id),
                    func.count(Sample.id).filter(Sample.feasible.is_(True)),
                    func.avg(Sample.mcot).filter(Sample.feasible.is_(True)), func.sum(Sample.solve_time))
             .join(FixedPoint, FixedPoint.id == Sample.fixed_point_id).where(Sample.job_id == job_id)
             .group_by(FixedPoint.id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star)
             .order_by(FixedPoint.xdot, FixedPoint.y))
        with self.session() as s:
            return [{"xdot": x, "y": y, "theta_star": th, "n": int(n), "n_feasible": int(nf),
                     "mean_mcot": float(m) if m is not None else None, "solve_time": float(t or 0.0)}
                    for x, y, th, n, nf, m, t in s.execute(q)]

    def stats(self) -> dict:
        with self.session() as s:
            counts = {name: int(s.scalar(select(func.count()).select_from(model)))
                      for name, model in (("jobs", Job), ("fixed_points", FixedPoint), ("samples", Sample),
                                          ("policies", Policy), ("plans", Plan))}
            feasible = int(s.scalar(select(func.count(Sample.id)).where(Sample.feasible.is_(True))))
            by_status = dict(s.execute(select(Job.status, func.count(Job.id)).group_by(Job.status)).all())
        return {"url": self.safe_url, "revision": current_revision(self.engine), **counts,
                "feasible_samples": feasible, "jobs_by_status": by_status}

    # ------------------------------------------------------------------ policies
    def add_policy(self, *, checkpoint: bytes, sha256: str, meta: dict, n_rows: int, job_id: int | None = None,
                   path: str | None = None) -> int:
        with self.session() as s:
            p = Policy(checkpoint=checkpoint, sha256=sha256, meta=meta, n_rows=n_rows, job_id=job_id, path=path,
                       valid=True)
            s.add(p)
            s.flush()
            return p.id

    def list_policies(self, *, limit: int = 100) -> list[dict]:
        q = select(*[c for c in Policy.__table__.columns if c.key != "checkpoint"]).order_by(Policy.id.desc()).limit(limit)
        with self.session() as s:
            return [dict(r._mapping) for r in s.execute(q)]

    def get_policy(self, policy_id: int | None = None) -> dict | None:
        """A policy with its bytes; None for the latest valid one."""
        q = select(Policy)
        q = q.where(Policy.id == policy_id) if policy_id is not None else \
            q.where(Policy.valid.is_(True)).order_by(Policy.created_at.desc(), Policy.id.desc()).limit(1)
        with self.session() as s:
            p = s.scalars(q).first()
            return _row(p) if p else None

    def latest_policy_id(self) -> int | None:
        with self.session() as s:
            return s.scalar(select(Policy.id).where(Policy.valid.is_(True))
                            .order_by(Policy.created_at.desc(), Policy.id.desc()).limit(1))

    def mark_policy_invalid(self, policy_id: int) -> None:
        with self.session() as s:
            s.execute(update(Policy).where(Policy.id == policy_id).values(valid=False))

    # ------------------------------------------------------------------ plans
    def add_plan(self, *, request: dict, result: dict, policy_id: int | None) -> int:
        with self.session() as s:
            p = Plan(request=request, result=result, policy_id=policy_id, found=bool(result.get("found")),
                     status=str(result.get("status")), n_steps=int(result.get("n_steps", 0)))
            s.add(p)
            s.flush()
            return p.id

    def get_plan(self, plan_id: int) -> dict | None:
        with self.session() as s:
            p = s.get(Plan, plan_id)
            return _row(p) if p else None

    def delete_job(self, job_id: int) -> None:
        with self.session() as s:
            s.execute(delete(Sample).where(Sample.job_id == job_id))
            s.execute(delete(Job).where(Job.id == job_id))


def isoformat(value) -> str | None:
    return value.isoformat() if isinstance(value, datetime) else value
