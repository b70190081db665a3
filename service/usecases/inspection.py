"""Inspecting the store: fixed points, the optimisation table, policies, counts."""

from __future__ import annotations

from datetime import datetime
from typing import Iterator

from pydantic import BaseModel, ConfigDict, Field

from db.records import ExportRow, FixedPointRecord, PolicyRecord, SampleRecord, as_dict
from db.store import StoreStats
from service.usecases.context import Context
from service.usecases.errors import NotFound
from service.usecases.fields import Id, Limit, Offset


class FixedPointsQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")

    job_id: Id | None = Field(None, description="only the fixed points of this job")
    limit: int = Field(1000, ge=1, le=10_000)
    offset: Offset = 0


class SamplesQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")

    job_id: Id | None = None
    fixed_point_id: Id | None = None
    feasible: bool | None = None
    limit: Limit = 100
    offset: Offset = 0


class ExportQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")

    job_id: Id | None = None
    fixed_point_id: Id | None = None
    feasible: bool | None = None


#: The rows as the store hands them out: typed records, shown as they are.
FixedPointView = FixedPointRecord
SampleView = SampleRecord


class SamplesPage(BaseModel):
    total: int
    limit: int
    offset: int
    items: list[SampleRecord]


class PolicyView(BaseModel):
    id: int
    created_at: datetime
    sha256: str
    n_rows: int
    job_id: int | None
    path: str | None
    valid: bool
    meta: dict

    @classmethod
    def of(cls, r: PolicyRecord) -> "PolicyView":
        return cls(**{k: v for k, v in as_dict(r).items() if k != "checkpoint"})


StatsView = StoreStats


def _require_job(ctx: Context, job_id: int | None) -> None:
    if job_id is not None and ctx.store.get_job(job_id) is None:
        raise NotFound(f"no job with id {job_id}")


def _require_fixed_point(ctx: Context, fixed_point_id: int | None) -> None:
    if fixed_point_id is not None and ctx.store.get_fixed_point(fixed_point_id) is None:
        raise NotFound(f"no fixed point with id {fixed_point_id}")


def fixed_points(ctx: Context, query: FixedPointsQuery = FixedPointsQuery()) -> list[FixedPointView]:
    _require_job(ctx, query.job_id)
    return ctx.store.fixed_points(job_id=query.job_id, limit=query.limit, offset=query.offset)


def samples(ctx: Context, query: SamplesQuery) -> SamplesPage:
    """A page of the optimisation table; an unknown job or fixed point is NotFound, not an empty page."""
    _require_job(ctx, query.job_id)
    _require_fixed_point(ctx, query.fixed_point_id)
    f = dict(job_id=query.job_id, fixed_point_id=query.fixed_point_id, feasible=query.feasible)
    rows = ctx.store.samples(**f, limit=query.limit, offset=query.offset)
    return SamplesPage(total=ctx.store.count_samples(**f), limit=query.limit, offset=query.offset, items=rows)


def export_rows(ctx: Context, query: ExportQuery) -> Iterator[ExportRow]:
    """The table joined with its fixed points (db.records.EXPORT_COLUMNS), streamed; checked first."""
    _require_job(ctx, query.job_id)
    _require_fixed_point(ctx, query.fixed_point_id)
    return ctx.store.export_rows(job_id=query.job_id, fixed_point_id=query.fixed_point_id, feasible=query.feasible)


def stats(ctx: Context) -> StoreStats:
    return ctx.store.stats()


def list_policies(ctx: Context, *, limit: int = 100, offset: int = 0) -> list[PolicyView]:
    return [PolicyView.of(p) for p in ctx.store.list_policies(limit=limit, offset=offset)]


def latest_policy(ctx: Context) -> PolicyView:
    p = ctx.store.get_policy(None, with_checkpoint=False)
    if p is None:
        raise NotFound("no policy has been trained yet")
    return PolicyView.of(p)


class Health(BaseModel):
    status: str
    database: str
    revision: str | None
    latest_policy_id: int | None
    jobs_by_status: dict[str, int]


def health(ctx: Context) -> Health:
    st = ctx.store.stats()
    return Health(status="ok", database=st.dialect, revision=st.revision, latest_policy_id=ctx.store.latest_policy_id(),
                  jobs_by_status=st.jobs_by_status)
