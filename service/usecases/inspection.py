"""Inspecting the store: fixed points, the optimisation table, policies, counts."""

from __future__ import annotations

from typing import ClassVar, Iterator, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from db.records import ExportRow, FixedPointRecord, PolicyRecord, SampleRecord
from db.store import SAMPLE_ORDERS, SampleFilter, StoreStats
from service.usecases.context import Context
from service.usecases.errors import NotFound, Unavailable
from service.usecases.fields import Id, Offset, Page, PageQuery, view_of
from service.usecases.robots import RobotName, robot_id_of


class FixedPointsQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot: RobotName | None = Field(None, description="only this robot's fixed points (default: every robot's)")
    job_id: Id | None = Field(None, description="only the fixed points of this job")
    limit: int = Field(1000, ge=1, le=10_000)
    offset: Offset = 0


class RowsFilter(BaseModel):
    """Which rows of the optimisation table, besides the job: every field given narrows them."""

    model_config = ConfigDict(extra="forbid")

    robot: RobotName | None = Field(None, description="only the rows of this robot's jobs (default: every robot's)")
    fixed_point_id: Id | None = Field(None, description="only this fixed point's rows")
    fixed_xdot: float | None = Field(None, allow_inf_nan=False,
                                     description="only the fixed point at this apex velocity (m/s; with fixed_y, "
                                                 "not with fixed_point_id)")
    fixed_y: float | None = Field(None, allow_inf_nan=False,
                                  description="only the fixed point at this apex height (m; with fixed_xdot, "
                                              "not with fixed_point_id)")
    feasible: bool | None = Field(None, description="only feasible (true) or infeasible (false) rows")
    level: float | None = Field(None, ge=0, allow_inf_nan=False,
                                description="only the initial conditions on this level set of V (0: the centre rows)")

    #: The rule on the parameters together (stated in the OpenAPI document's 422 of every route that takes them).
    RULE: ClassVar[str] = ("only one of fixed_xdot and fixed_y is given (they name a fixed point together), or "
                           "they are given beside fixed_point_id (a fixed point is named one way)")

    @model_validator(mode="after")
    def _coordinates_together(self):
        if (self.fixed_xdot is None) != (self.fixed_y is None):
            raise ValueError("fixed_xdot and fixed_y name a fixed point together: give both or neither")
        if self.fixed_xdot is not None and self.fixed_point_id is not None:
            raise ValueError("name the fixed point by fixed_point_id or by fixed_xdot and fixed_y, not both")
        return self

    def where(self, **more) -> SampleFilter:
        """The store's filter; `more`: what the request names by reference (its robot's id, a path's job)."""
        return SampleFilter(**self.model_dump(include=set(SampleFilter.__dataclass_fields__)), **more)


class SamplesFilter(RowsFilter):
    """GET /samples, GET /samples.csv and `hopper db export` take this one filter (GET
    /jobs/{id}/samples.csv the same, with the job in its path)."""

    job_id: Id | None = Field(None, description="only this job's rows")


SampleOrder = Literal[SAMPLE_ORDERS]


class SamplesQuery(SamplesFilter, PageQuery):
    order: SampleOrder = Field("key", description="key: by job, fixed point and initial condition (the index's "
                               "order); mcot: the lowest cost of transport first (the best rows); -mcot: the "
                               "highest; solve_time, v_next likewise; rows without the value come last")


ExportQuery = SamplesFilter


#: The rows as the store hands them out: typed records, shown as they are.
FixedPointView = FixedPointRecord
SampleView = SampleRecord


SamplesPage = Page[SampleRecord]


#: A policy as stored, without its checkpoint's bytes.
PolicyView = view_of(PolicyRecord, "PolicyView", doc="A trained policy: what it was trained on, its checksum, "
                     "validation and whether it is valid.", exclude=("checkpoint", "path"),  # no server path
                     train_job_id=(int | None, Field(description="the training job that made it (none when trained "
                                                                  "from the CLI)")),
                     trained_on=(list[int] | None, Field(description="the optimisation jobs whose rows it was "
                                                                     "fitted to")))


StatsView = StoreStats


def _require_job(ctx: Context, job_id: int | None) -> None:
    if job_id is not None and ctx.store.jobs.get(job_id) is None:
        raise NotFound(f"no job with id {job_id}")


def _require_fixed_point(ctx: Context, fixed_point_id: int | None) -> None:
    if fixed_point_id is not None and ctx.store.fixed_points.get(fixed_point_id) is None:
        raise NotFound(f"no fixed point with id {fixed_point_id}")


def _checked(ctx: Context, f: RowsFilter, job_id: int | None = None) -> SampleFilter:
    """The filter, once every job and fixed point it names exists (NotFound otherwise, never an empty page)."""
    job_id = getattr(f, "job_id", None) if job_id is None else job_id
    _require_job(ctx, job_id)
    _require_fixed_point(ctx, f.fixed_point_id)
    if f.fixed_xdot is not None and not ctx.store.fixed_points.list(xdot=f.fixed_xdot, y=f.fixed_y, limit=1):
        raise NotFound(f"no fixed point at ({f.fixed_xdot:g}, {f.fixed_y:g})")
    robot_id = robot_id_of(ctx, f.robot)
    return f.where(robot_id=robot_id) if isinstance(f, SamplesFilter) else f.where(job_id=job_id, robot_id=robot_id)


def fixed_points(ctx: Context, query: FixedPointsQuery = FixedPointsQuery()) -> list[FixedPointView]:
    _require_job(ctx, query.job_id)
    return ctx.store.fixed_points.list(job_id=query.job_id, limit=query.limit, offset=query.offset,
                                       robot_id=robot_id_of(ctx, query.robot))


def fixed_point(ctx: Context, fixed_point_id: int) -> FixedPointView:
    fp = ctx.store.fixed_points.get(fixed_point_id)
    if fp is None:
        raise NotFound(f"no fixed point with id {fixed_point_id}")
    return fp


def samples(ctx: Context, query: SamplesQuery) -> SamplesPage:
    """A page of the optimisation table, each row with its fixed point's coordinates."""
    rows, total = ctx.store.samples.page_and_total(query.where(robot_id=robot_id_of(ctx, query.robot)),
                                                    limit=query.limit, offset=query.offset, order=query.order)
    if total == 0:
        _checked(ctx, query)  # an empty page: NotFound when the job or fixed point it names does not exist
    return SamplesPage.of(query, rows, total)


def export_rows(ctx: Context, query: RowsFilter, *, job_id: int | None = None) -> Iterator[ExportRow]:
    """The table joined with its fixed points (db.records.EXPORT_COLUMNS), streamed; checked first.
    `job_id` is the job of a per-job export (GET /jobs/{id}/samples.csv). At most
    HOPPER_MAX_EXPORTS stream at once (a slot is held until the stream ends or is dropped); beyond
    that Unavailable at once, before anything is streamed."""
    where = _checked(ctx, query, job_id)
    if not ctx.exports.acquire(blocking=False):
        raise Unavailable(f"{ctx.settings.max_exports} exports are being streamed already "
                          "(HOPPER_MAX_EXPORTS); retry")
    return _released_at_end(ctx.store.samples.export(where), ctx.exports)


def _released_at_end(rows: Iterator[ExportRow], slot) -> Iterator[ExportRow]:
    try:
        yield from rows
    finally:  # also when the reader went away (the generator is closed)
        slot.release()


class PoliciesQuery(PageQuery):
    robot: RobotName | None = Field(None, description="only this robot's policies (default: every robot's)")


PoliciesPage = Page[PolicyView]


def list_policies(ctx: Context, query: PoliciesQuery = PoliciesQuery()) -> PoliciesPage:
    robot_id = robot_id_of(ctx, query.robot)
    items = [PolicyView.model_validate(p) for p in ctx.store.policies.list(limit=query.limit, offset=query.offset,
                                                                           robot_id=robot_id)]
    return PoliciesPage.of(query, items, ctx.store.policies.count(robot_id=robot_id))


def policy(ctx: Context, policy_id: int) -> PolicyView:
    p = ctx.store.policies.get(policy_id, with_checkpoint=False)
    if p is None:
        raise NotFound(f"no policy with id {policy_id}")
    return PolicyView.model_validate(p)


def latest_policy(ctx: Context, robot: str | None = None) -> PolicyView:
    """The newest valid policy (of `robot` when named: the one its plans use)."""
    if robot is None:
        p = ctx.store.policies.get(None, with_checkpoint=False)
    else:
        p = ctx.store.policies.latest(robot_id=robot_id_of(ctx, robot), with_checkpoint=False)
    if p is None:
        raise NotFound("no policy has been trained yet" + (f" for the robot {robot!r}" if robot else ""))
    return PolicyView.model_validate(p)


class Health(BaseModel):
    """Liveness, as a probe calls it every few seconds: answered from memory, touching no table."""

    status: str
    version: str
    database: str = Field(description="the store's kind (sqlite, postgresql)")
    revision: str | None = Field(description="the schema's revision when the service started")


def health(ctx: Context) -> Health:
    from service import __version__

    return Health(status="ok", version=__version__, database=ctx.store.dialect, revision=ctx.revision)


#: The store's counts (GET /stats, `hopper db stats`): every table counted, so not for a probe.
Stats = view_of(StoreStats, "Stats", doc="Row counts of every table, jobs by status, the latest policy, and the rows "
                "per robot.", exclude=("url",), latest_policy_id=(int | None, None),
                robots=(dict[str, dict[str, int]], Field(default_factory=dict, description="robot name -> rows per "
                                                                                           "table that belong to it")))


def stats(ctx: Context) -> Stats:
    per_robot = {c.name: {k: v for k, v in vars(c).items() if k not in ("robot_id", "name")}
                 for c in ctx.store.robots.counts()}
    return Stats.model_validate(ctx.store.stats()).model_copy(update={"latest_policy_id": ctx.store.policies.latest_id(),
                                                                      "robots": per_robot})


#: The most rows the dashboard draws for one fixed point of a job (a scatter of more is unreadable anyway).
MAX_SCATTER_ROWS = 20_000


def fixed_point_rows(ctx: Context, job_id: int, fixed_point_id: int) -> tuple[list[SampleView], int]:
    """A job's rows at one fixed point, in the index's order (at most MAX_SCATTER_ROWS), and how many there are."""
    where = _checked(ctx, RowsFilter(fixed_point_id=fixed_point_id), job_id)
    return ctx.store.samples.page_and_total(where, limit=MAX_SCATTER_ROWS)


#: The table page's orders, as its select shows them.
SAMPLE_ORDER_LABELS = {"key": "job, fixed point, initial condition", "mcot": "best rows first (lowest MCOT)",
                       "-mcot": "highest MCOT first", "solve_time": "fastest solves first",
                       "-solve_time": "slowest solves first", "v_next": "lowest V after the step first",
                       "-v_next": "highest V after the step first"}
assert set(SAMPLE_ORDER_LABELS) == set(SAMPLE_ORDERS)


def _fig5_labels() -> tuple[str, ...]:
    from workers.validate import BIN_LABELS

    return BIN_LABELS


FIG5_BIN_LABELS = _fig5_labels()


def ellipse_of(report) -> dict:
    """The semi-axes of the region-of-attraction ellipse V = c of a job's Lyapunov function (its settings'
    s1, s2, c; the model's defaults for a job without them)."""
    from workers.jobspec import OptimiseJobSpec
    from workers.model import OrbitalLyapunov

    try:
        L = OptimiseJobSpec.from_dict(report.parameters).optimise_settings.lyapunov
    except (TypeError, ValueError, KeyError):  # not an optimisation job's parameters
        L = OrbitalLyapunov()
    d1, d2 = L.deltas
    return {"d_xdot": float(d1), "d_y": float(d2), "c": float(L.c)}


class Outcome(BaseModel):
    status: str
    feasible: bool
    rows: int


def job_outcomes(ctx: Context, job_id: int) -> list[Outcome]:
    """An optimisation job's rows by solver status and feasibility (solved, infeasible, iteration limit, failed)."""
    _require_job(ctx, job_id)
    return [Outcome(status=st, feasible=f, rows=n) for (st, f), n in ctx.store.samples.outcomes(job_id=job_id).items()]
