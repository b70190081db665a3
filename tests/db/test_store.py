"""The result store against SQLite and the real Postgres server: migrations, upserts, the view, typed records."""

import pytest
from sqlalchemy import inspect, text

from db.errors import DatabaseUnavailable, InvalidDatabaseURL, NotMigrated
from db.models import Base
from db.records import JobKind, JobRecord, JobStatus
from db.session import UNKNOWN, current_revision, downgrade, files_head, head_revision, stamped_revision
from db.store import Store

VIEW_COLUMNS = ["fixed_xdot", "fixed_y", "xdot", "y", "theta", "p_c", "p_r", "next_xdot", "next_y", "mcot",
                "feasible", "job_id", "ic_index", "level", "angle_index", "v_k", "v_next", "status"]


def _row(i, **over):
    r = dict(ic_index=i, level=0.25, angle_index=i, xdot=2.0 + i / 10, y=1.3, theta=0.15, p_c=100.0, p_r=0.0,
             next_xdot=2.0, next_y=1.31, v_k=0.25, v_next=0.02, step_mcot=0.7 + i / 100, feasible=True, status="solved",
             message="optimum found", nit=12, nfev=48, solve_time=0.005, worker="host/node/1")
    r.update(over)
    return r


def test_migrations_from_empty(store):
    assert current_revision(store.engine) == head_revision(store.engine) == "0017"
    insp = inspect(store.engine)
    assert {"jobs", "fixed_points", "samples", "policies", "plans", "executions"} <= set(insp.get_table_names())
    assert "optimisation_table" in insp.get_view_names()
    # the ORM models and the migrations describe the same columns
    for table in Base.metadata.sorted_tables:
        assert {c["name"] for c in insp.get_columns(table.name)} == {c.name for c in table.columns}, table.name


def test_view_columns(store):
    job = store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=1)
    fp = store.fixed_points.upsert(xdot=2.0, y=1.3, theta_star=0.16, cycle_mcot=0.75, params={"m": 80.0})
    store.samples.upsert(job_id=job.id, fixed_point_id=fp, rows=[_row(0)])
    with store.engine.connect() as c:
        res = c.execute(text("SELECT * FROM optimisation_table"))
        assert list(res.keys()) == VIEW_COLUMNS
        row = res.one()
    assert row.fixed_xdot == 2.0 and row.theta == 0.15 and row.job_id == job.id and bool(row.feasible)


def test_upsert_is_idempotent(store):
    job = store.jobs.create(kind=JobKind.OPTIMISE, parameters={"x": 1}, n_total=5).id
    fp = store.fixed_points.upsert(xdot=3.0, y=1.5, theta_star=0.227, cycle_mcot=0.67, params={"m": 80.0})
    assert store.fixed_points.upsert(xdot=3.0, y=1.5, theta_star=0.227, cycle_mcot=0.67, params={"m": 80.0}) == fp
    rows = [_row(i) for i in range(5)]
    store.samples.upsert(job_id=job, fixed_point_id=fp, rows=rows)
    ids_before = [r.id for r in store.samples.page(job_id=job)]
    store.samples.upsert(job_id=job, fixed_point_id=fp, rows=rows)  # a retried task writes the same rows again
    assert store.samples.count(job_id=job) == 5
    assert [r.id for r in store.samples.page(job_id=job)] == ids_before
    # a later result for the same key replaces the row's values, still one row
    store.samples.upsert(job_id=job, fixed_point_id=fp, rows=[_row(2, feasible=False, status="infeasible", step_mcot=None)])
    assert store.samples.count(job_id=job) == 5
    assert store.samples.count(job_id=job, feasible=False) == 1
    assert store.jobs.refresh_counts(job) == (5, 1)
    j = store.jobs.get(job)
    assert (j.n_done, j.n_infeasible) == (5, 1)


def test_fixed_points_are_keyed_by_model_parameters(store):
    a = store.fixed_points.upsert(xdot=2.0, y=1.3, theta_star=0.16, cycle_mcot=0.75, params={"m": 80.0, "k": 32000.0})
    b = store.fixed_points.upsert(xdot=2.0, y=1.3, theta_star=0.17, cycle_mcot=0.8, params={"m": 80.0, "k": 30000.0})
    assert a != b and len(store.fixed_points.list()) == 2


def test_jobs_lifecycle_and_typed_records(store):
    j = store.jobs.create(kind=JobKind.OPTIMISE, parameters={"a": [1, 2]}, n_total=3)
    assert isinstance(j, JobRecord) and j.status is JobStatus.QUEUED and j.kind is JobKind.OPTIMISE
    assert j.parameters == {"a": [1, 2]} and j.created_at.tzinfo is not None  # UTC, SQLite included
    assert store.jobs.claim(j.id) is True
    assert store.jobs.claim(j.id) is False  # only one process can take a queued job
    store.jobs.update(j.id, status=JobStatus.COMPLETED, result={"ok": 1})
    j2 = store.jobs.get(j.id)
    assert j2.status is JobStatus.COMPLETED and j2.finished_at is not None and j2.result == {"ok": 1}
    with pytest.raises(ValueError, match="is not a valid JobStatus"):
        store.jobs.update(j.id, status="done")
    assert store.jobs.get(999) is None
    for beyond in (2**31, 2**63, 2**70):  # Postgres ids are 32-bit, SQLite's 64: no overflow, just none
        assert store.jobs.get(beyond) is None


def test_transition_and_delete_are_conditional(store):
    j = store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=1).id
    fp = store.fixed_points.upsert(xdot=2.0, y=1.3, theta_star=0.16, cycle_mcot=0.75, params={"m": 80.0})
    store.samples.upsert(job_id=j, fixed_point_id=fp, rows=[_row(0), _row(1)])
    assert not store.jobs.transition(j, from_status=[JobStatus.RUNNING], to_status=JobStatus.CANCELLED)
    assert store.jobs.delete(j, statuses=[JobStatus.CANCELLED]) is None  # queued: refused, nothing deleted
    assert store.samples.count(job_id=j) == 2
    assert store.jobs.transition(j, from_status=[JobStatus.QUEUED], to_status=JobStatus.CANCELLED)
    assert store.jobs.delete(j, statuses=[JobStatus.CANCELLED]) == 2
    assert store.jobs.get(j) is None and store.samples.count(job_id=j) == 0


def test_creating_a_store_opens_nothing_and_migration_is_explicit(pg_database):
    s = Store(pg_database)  # no connection, no schema yet
    with pytest.raises(NotMigrated, match="not migrated: run `hopper db upgrade"):
        s.require_migrated()
    assert s.migrate() == "0017"
    s.require_migrated()
    s.close()


def test_the_revisions_read_without_alembic_are_alembics(db_url):
    """files_head and stamped_revision (a command's start reads them instead of loading Alembic) say what
    Alembic says: on an empty database, at the head, and one revision behind (not migrated, and migrated again)."""
    s = Store(db_url)
    try:
        head = head_revision(s.engine)  # Alembic's answer: the truth the fast reads must agree with
        previous = f"{int(head) - 1:04d}"
        assert files_head() == head
        assert stamped_revision(s.engine) is None is current_revision(s.engine)
        assert s.migrate() == head and stamped_revision(s.engine) == current_revision(s.engine) == head
        s.require_migrated()
        downgrade(s.engine, previous)
        assert stamped_revision(s.engine) == current_revision(s.engine) == previous
        with pytest.raises(NotMigrated):
            s.require_migrated()
        assert s.migrate() == head and stamped_revision(s.engine) == head
        with s.engine.begin() as c:  # two rows (branches Alembic would name): left to Alembic to read
            c.execute(text(f"INSERT INTO alembic_version (version_num) VALUES ('{previous}')"))
        assert stamped_revision(s.engine) is UNKNOWN
    finally:
        s.close()


def test_unreachable_server_is_a_clear_error():
    s = Store("postgresql://postgres:secret@127.0.0.1:1/nothing")
    with pytest.raises(DatabaseUnavailable, match=r"^cannot migrate postgresql at 127.0.0.1:1$") as e:
        s.migrate()
    # the message (what a client may see) names the kind and host only; the operator's detail has the URL
    assert "postgres:" not in str(e.value) and "nothing" not in str(e.value)
    assert e.value.detail.startswith("postgresql+psycopg://postgres:***@127.0.0.1:1/nothing: ")
    assert "secret" not in e.value.detail


@pytest.mark.parametrize("url,message", [
    ("foo://bar", "unsupported database 'foo'"),
    ("mysql://root:pw@localhost/test", "unsupported database 'mysql'"),
    ("not a url", "malformed database URL"),
    ("postgresql://u:pw@host", "no database name"),
])
def test_bad_urls_are_refused_at_once_without_the_password(url, message):
    with pytest.raises(InvalidDatabaseURL, match=message) as e:
        Store(url)
    assert "pw" not in str(e.value)


def test_non_finite_numbers_in_json_columns_are_stored_as_null(store):
    # JSON has no NaN or infinity: Postgres refuses them; both back ends now store null
    j = store.jobs.create(kind=JobKind.TRAIN, parameters={"a": float("nan"), "b": [1.0, float("inf")]})
    store.jobs.update(j.id, result={"max_v_next": float("inf"), "ok": 1.5})
    back = store.jobs.get(j.id)
    assert back.parameters == {"a": None, "b": [1.0, None]} and back.result == {"max_v_next": None, "ok": 1.5}


def test_an_export_in_small_pages_is_the_same_rows_in_the_same_order(store):
    from tests.helpers import store_paper_table

    job = store_paper_table(store)
    whole = list(store.samples.export(job_id=job, page=10_000))
    paged = list(store.samples.export(job_id=job, page=7))  # 105 pages, each its own transaction
    assert paged == whole and len(whole) == 735
    keys = [(r.job_id, r.fixed_xdot, r.fixed_y, r.ic_index) for r in whole]
    assert keys == sorted(keys) and len(set(keys)) == 735
    assert list(store.samples.export(job_id=job, feasible=False, page=5)) == [r for r in whole if not r.feasible]


def test_a_pool_with_every_connection_taken_answers_busy_at_once(db_url):
    from sqlalchemy.exc import TimeoutError as PoolTimeout

    from db.errors import DatabaseBusy
    from db.session import POOL_TIMEOUT_SECONDS

    s = Store(db_url)
    s.migrate()
    held = [s.engine.connect() for _ in range(s.engine.pool.size() + s.engine.pool._max_overflow)]
    try:
        retries = s.retries
        with pytest.raises(DatabaseBusy, match="busy .*every connection of the pool is in use.*retry") as busy:
            s.jobs.count()
        # the pool's own refusal once its timeout (0.5 s, not its old 30 s) ran out, answered without a retry
        assert isinstance(busy.value.__cause__, PoolTimeout)
        assert s.engine.pool.timeout() == POOL_TIMEOUT_SECONDS == 0.5 and s.retries == retries
    finally:
        for c in held:
            c.close()
    assert s.jobs.count() == 0  # and it serves again once they are back
    s.close()


def test_a_page_of_one_jobs_fixed_point_is_read_through_an_index(store):
    from db.repositories.samples import SampleFilter

    # the query page() issues now (the page's ids first, then their rows), not a copy of it
    q = store.samples.page_query(SampleFilter(job_id=1, fixed_point_id=2), limit=100)
    sql = str(q.compile(store.engine, compile_kwargs={"literal_binds": True}))
    with store.engine.connect() as c:
        if store.dialect == "postgresql":
            c.exec_driver_sql("SET enable_seqscan = off")  # an empty test table: ask whether an index can serve it
            plan = "\n".join(r[0] for r in c.exec_driver_sql(f"EXPLAIN {sql}"))
            assert "Index" in plan and "uq_samples_job_fp_ic" in plan, plan
        else:
            rows = list(c.exec_driver_sql(f"EXPLAIN QUERY PLAN {sql}"))  # (id, parent, -, detail)
            plan = "\n".join(str(r[-1]) for r in rows)
            # the page's ids (ordered, offset, limited over the whole job) are read in the index's order, with
            # no sort; only the page's own 100 rows are sorted after
            (sub,) = [r[0] for r in rows if str(r[-1]).startswith("LIST SUBQUERY")]
            inside = [str(r[-1]) for r in rows if r[1] == sub]
            assert any("INDEX" in d and "(job_id=? AND fixed_point_id=?)" in d for d in inside), plan
            assert not any("TEMP B-TREE" in d for d in inside), plan
