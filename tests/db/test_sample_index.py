"""GET /samples by job and fixed point is read through the (job_id, fixed_point_id, ic_index) index on
both stores (EXPLAIN), not by walking the job's rows: its cost does not grow with the table."""

from __future__ import annotations

import json

from sqlalchemy import text

from db.records import JobKind
from db.repositories.samples import SampleFilter
from tests.helpers import store_paper_table


def _nodes(node):
    yield node
    for child in node.get("Plans", []):
        yield from _nodes(child)


def _samples_access(store, where: SampleFilter) -> str:
    """How the query reaches the samples table: the index and its condition (Postgres), or SQLite's
    query plan line for it."""
    q = store.samples.page_query(where, limit=100)
    sql = str(q.compile(store.engine, compile_kwargs={"literal_binds": True}))
    with store.engine.connect() as c:
        if store.dialect == "postgresql":
            # (a table this small is cheaper read whole: with sequential scans priced out, the planner shows
            # which index, if any, can answer the query, and with what condition)
            c.execute(text("ANALYZE samples"))
            c.execute(text("SET enable_seqscan = off"))
            plan = c.execute(text(f"EXPLAIN (FORMAT JSON) {sql}")).scalar()
            plan = json.loads(plan) if isinstance(plan, str) else plan
            nodes = [n for n in _nodes(plan[0]["Plan"]) if "Index Name" in n and "samples" in json.dumps(n)
                     or n.get("Relation Name") == "samples"]
            return " | ".join(f"{n['Node Type']} {n.get('Index Name', '')} {n.get('Index Cond', '')}" for n in nodes)
        return " | ".join(row[-1] for row in c.execute(text(f"EXPLAIN QUERY PLAN {sql}")) if "samples" in row[-1])


def test_rows_of_a_job_and_a_fixed_point_are_found_by_the_index(store):
    # a job the size of a whole-box table's slice (40 fixed points x 500 rows), and a second job
    # beside it: large enough that the planners choose by the cost of walking rows, as on 10^5 rows
    template = store.samples.page(job_id=store_paper_table(store), limit=1)[0].__dict__
    fps = [store.fixed_points.upsert(xdot=1.0 + 0.1 * i, y=1.5, theta_star=0.1, cycle_mcot=0.5, params={"k": i})
           for i in range(40)]
    jobs = [store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=0).id for _ in range(2)]
    for job in jobs:
        store.samples.upsert_many(job_id=job, rows_by_fixed_point={
            fp: [{**template, "ic_index": i} for i in range(500)] for fp in fps})
    job, fp = jobs[0], store.fixed_points.get(fps[29])
    for where in (SampleFilter(job_id=job, fixed_xdot=fp.xdot, fixed_y=fp.y), SampleFilter(job_id=job,
                                                                                          fixed_point_id=fp.id)):
        access = _samples_access(store, where)
        assert "Seq Scan" not in access and "SCAN samples" not in access, access
        assert "fixed_point_id" in access, access  # the index's second column is used, not only job_id
        if store.dialect == "postgresql":
            assert "uq_samples_job_fp_ic" in access, access
        else:  # the page's ids by the index (covering: no row read), then its rows by their ids
            assert all(step.startswith("SEARCH samples USING") for step in access.split(" | ")), access
            assert "INDEX sqlite_autoindex_samples_1 (job_id=? AND fixed_point_id=?)" in access, access
        assert [r.fixed_point_id for r in store.samples.page(where, limit=600)] == [fp.id] * 500
