"""The samples table: the optimisation table's rows, (job, fixed point, x_k) -> u_k, upserted."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Iterable, Iterator

from sqlalchemy import func, select, tuple_

from db.models import FixedPoint, Job, Sample, utcnow
from db.records import SAMPLE_COLUMNS, ExportRow, SampleRecord
from db.repositories.fixed_points import COORDINATE_TOLERANCE
from db.transaction import Repository

#: Rows an export reads per transaction: a slow reader of a long export holds no connection between pages.
EXPORT_PAGE = 5000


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
    fixed_point_ids: tuple[int, ...] | None = None  # what resolved() makes of the coordinates
    robot_id: int | None = None  # the rows of this robot's jobs

    def coordinates(self):
        """The fixed points at the filter's coordinates (a query of their ids)."""
        at = select(FixedPoint.id)
        if self.fixed_xdot is not None:
            at = at.where(func.abs(FixedPoint.xdot - self.fixed_xdot) <= COORDINATE_TOLERANCE)
        if self.fixed_y is not None:
            at = at.where(func.abs(FixedPoint.y - self.fixed_y) <= COORDINATE_TOLERANCE)
        return at

    def narrow(self, q):
        """The query (which joins FixedPoint) narrowed to the rows the filter names."""
        if self.job_id is not None:
            q = q.where(Sample.job_id == self.job_id)
        if self.robot_id is not None:  # a sample is its job's robot's
            q = q.where(Sample.job_id.in_(select(Job.id).where(Job.robot_id == self.robot_id)))
        if self.fixed_point_id is not None:
            q = q.where(Sample.fixed_point_id == self.fixed_point_id)
        if self.fixed_xdot is not None:  # coordinates as typed or as stored: equal to 1e-9
            q = q.where(func.abs(FixedPoint.xdot - self.fixed_xdot) <= COORDINATE_TOLERANCE)
        if self.fixed_y is not None:
            q = q.where(func.abs(FixedPoint.y - self.fixed_y) <= COORDINATE_TOLERANCE)
        if self.fixed_point_ids is not None:
            q = q.where(Sample.fixed_point_id.in_(self.fixed_point_ids))
        if self.feasible is not None:
            q = q.where(Sample.feasible.is_(bool(self.feasible)))
        if self.level is not None:
            q = q.where(func.abs(Sample.level - self.level) <= COORDINATE_TOLERANCE)
        return q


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


def _joined(*cols):
    return select(*cols).join(FixedPoint, FixedPoint.id == Sample.fixed_point_id)


def _resolved_in(s, where: SampleFilter) -> SampleFilter:
    """SampleRepository.resolved() within a session."""
    if where.fixed_xdot is None and where.fixed_y is None:
        return where
    return replace(where, fixed_xdot=None, fixed_y=None,
                   fixed_point_ids=tuple(int(i) for i in s.scalars(where.coordinates())))


#: The orders a page may be read in: the index's (the default), or by a column, rows without a value last
#: ("mcot": the best rows first). Ties are broken by the id, so paging is stable.
SAMPLE_ORDERS = ("key", "mcot", "-mcot", "solve_time", "-solve_time", "v_next", "-v_next")
_ORDER_COLUMNS = {"mcot": Sample.step_mcot, "solve_time": Sample.solve_time, "v_next": Sample.v_next}


def _order_by(order: str):
    if order == "key":
        return (Sample.job_id, Sample.fixed_point_id, Sample.ic_index)
    if order not in SAMPLE_ORDERS:
        raise ValueError(f"unknown order {order!r}; one of {', '.join(SAMPLE_ORDERS)}")
    col = _ORDER_COLUMNS[order.lstrip("-")]
    return (col.is_(None), col.desc() if order.startswith("-") else col.asc(), Sample.id)


def _page_query(where: SampleFilter, limit: int, offset: int, order: str = "key"):
    """The page's rows in two steps: the ids of the page first (ordered and offset over narrow rows), then
    those rows with their fixed points. Sorting whole joined rows to skip 40,000 of them took 275 ms on
    SQLite (100,000 rows, by MCOT); the ids alone, 64 ms (bench/dashboard.py)."""
    coords = where.fixed_xdot is not None or where.fixed_y is not None  # (resolved() leaves none)
    ids = where.narrow(_joined(Sample.id) if coords else select(Sample.id))
    ids = ids.order_by(*_order_by(order)).limit(limit).offset(offset)
    q = _joined(Sample, FixedPoint.xdot, FixedPoint.y).where(Sample.id.in_(ids.scalar_subquery()))
    return q.order_by(*_order_by(order))


class SampleRepository(Repository):
    def _upsert_statement(self):
        # One statement, compiled once and run with many parameter sets (executemany: psycopg's
        # pipelined insertmanyvalues, SQLite's native one): building a VALUES list per chunk cost
        # the driver more CPU than the database spent storing it.
        if getattr(self, "_upsert", None) is None:
            stmt = self.tx.insert(Sample.__table__)  # the table: the ORM's bulk path costs more than it does
            self._upsert = stmt.on_conflict_do_update(
                index_elements=["job_id", "fixed_point_id", "ic_index"],
                set_={c: getattr(stmt.excluded, c) for c in SAMPLE_COLUMNS if c != "ic_index"})
        return self._upsert

    def upsert(self, *, job_id: int, fixed_point_id: int, rows: Iterable[dict]) -> int:
        """Insert or replace rows keyed by (job, fixed point, ic_index); returns how many were written."""
        return self.upsert_many(job_id=job_id, rows_by_fixed_point={fixed_point_id: rows})

    def upsert_many(self, *, job_id: int, rows_by_fixed_point: dict[int, Iterable[dict]]) -> int:
        """upsert() for rows of several fixed points at once, in one transaction."""
        now = utcnow()
        values = [{**{c: r.get(c) for c in SAMPLE_COLUMNS}, "job_id": job_id, "fixed_point_id": fp,
                   "created_at": now} for fp, rows in rows_by_fixed_point.items() for r in rows]
        if not values:
            return 0
        stmt = self._upsert_statement()

        def fn(s):
            s.connection().execute(stmt, values)
            return len(values)

        return self.tx.run(fn)

    def done_keys(self, *, job_id: int) -> set[tuple[int, int]]:
        q = select(Sample.fixed_point_id, Sample.ic_index).where(Sample.job_id == job_id)
        return self.tx.run(lambda s: {(fp, ic) for fp, ic in s.execute(q)})

    def page_and_total(self, where: SampleFilter, *, limit: int = 100, offset: int = 0, order: str = "key"
                       ) -> tuple[list[SampleRecord], int]:
        """page() and count() in one transaction (a round trip here costs about 0.5 ms: GET /samples
        made six of them)."""
        def fn(s):
            w = _resolved_in(s, where)
            rows = [SampleRecord.from_orm(r, fixed_xdot=x, fixed_y=y)
                    for r, x, y in s.execute(_page_query(w, limit, offset, order))]
            if offset == 0 and len(rows) < limit:
                return rows, len(rows)  # the whole of it is on this page
            return rows, int(s.scalar(w.narrow(_joined(func.count(Sample.id)))))

        return self.tx.run(fn)

    def page(self, where: SampleFilter | None = None, *, limit: int = 100, offset: int = 0,
             **fields) -> list[SampleRecord]:
        """A page of rows, each with its fixed point's coordinates; `where` or SampleFilter's fields."""
        q = self.page_query(where or SampleFilter(**fields), limit=limit, offset=offset)
        return self.tx.run(lambda s: [SampleRecord.from_orm(r, fixed_xdot=x, fixed_y=y) for r, x, y in s.execute(q)])

    def resolved(self, where: SampleFilter) -> SampleFilter:
        """The filter with its fixed point coordinates turned into the fixed points' ids (a small query
        first): the rows are then found by the (job_id, fixed_point_id, ic_index) index, where a filter
        on the joined coordinates had Postgres walk every row of the job (measured by EXPLAIN)."""
        if where.fixed_xdot is None and where.fixed_y is None:
            return where
        return self.tx.run(lambda s: _resolved_in(s, where))

    def page_query(self, where: SampleFilter, *, limit: int = 100, offset: int = 0):
        """The SELECT of page(), in the order of the (job_id, fixed_point_id, ic_index) index."""
        return _page_query(self.resolved(where), limit, offset)

    def count(self, where: SampleFilter | None = None, **fields) -> int:
        q = self.resolved(where or SampleFilter(**fields)).narrow(_joined(func.count(Sample.id)))
        return self.tx.run(lambda s: int(s.scalar(q)))

    def count_feasible(self) -> int:
        return self.count(feasible=True)

    def export(self, where: SampleFilter | None = None, *, page: int = EXPORT_PAGE, **fields) -> Iterator[ExportRow]:
        """Samples joined with their fixed point, in ExportRow order, streamed a page at a time: each
        page is one short transaction that continues after the last row's key (keyset paging), so a
        reader who stops reading holds no connection and the database never holds a cursor open."""
        cols = [Sample.job_id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star] + \
               [getattr(Sample, c) for c in SAMPLE_COLUMNS]
        key = (Sample.job_id, FixedPoint.xdot, FixedPoint.y, Sample.ic_index)  # unique within the table
        first = self.resolved(where or SampleFilter(**fields)).narrow(_joined(*cols)).order_by(*key).limit(page)
        at = (0, 1, 2, 4)  # the key's places in a row: job, the fixed point's xdot and y, ic_index
        last = None
        while True:
            q = first if last is None else first.where(tuple_(*key) > tuple_(*last))
            rows = self.tx.run(lambda s: s.execute(q).all())
            for row in rows:
                yield ExportRow(*row)
            if len(rows) < page:
                return
            last = tuple(rows[-1][i] for i in at)

    def job_summary(self, *, job_id: int) -> list[FixedPointSummary]:
        """Per fixed point of the job: initial conditions, feasible share, mean MCOT, solver time."""
        q = (_joined(FixedPoint.id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star, func.count(Sample.id),
                     func.count(Sample.id).filter(Sample.feasible.is_(True)),
                     func.avg(Sample.step_mcot).filter(Sample.feasible.is_(True)), func.sum(Sample.solve_time))
             .where(Sample.job_id == job_id)
             .group_by(FixedPoint.id, FixedPoint.xdot, FixedPoint.y, FixedPoint.theta_star)
             .order_by(FixedPoint.xdot, FixedPoint.y))
        return self.tx.run(lambda s: [
            FixedPointSummary(int(i), x, y, th, int(n), int(nf), float(m) if m is not None else None, float(t or 0.0))
            for i, x, y, th, n, nf, m, t in s.execute(q)])

    def outcomes(self, *, job_id: int) -> dict[tuple[str, bool], int]:
        """The job's rows counted by (solver status, feasible): the breakdown a user reads first."""
        q = (select(Sample.status, Sample.feasible, func.count(Sample.id)).where(Sample.job_id == job_id)
             .group_by(Sample.status, Sample.feasible).order_by(func.count(Sample.id).desc()))
        return self.tx.run(lambda s: {(st, bool(f)): int(n) for st, f, n in s.execute(q)})

    def orphans(self) -> int:
        """Samples whose job or fixed point is missing (impossible with foreign keys on; checked anyway)."""
        q = (select(func.count(Sample.id)).outerjoin(Job, Job.id == Sample.job_id)
             .outerjoin(FixedPoint, FixedPoint.id == Sample.fixed_point_id)
             .where((Job.id.is_(None)) | (FixedPoint.id.is_(None))))
        return self.tx.run(lambda s: int(s.scalar(q)))
