"""The result store against SQLite and the real Postgres server: migrations, upserts, the view."""

import pytest
from sqlalchemy import inspect, text

from db.models import Base
from db.session import current_revision, head_revision
from db.store import Store, StoreError

VIEW_COLUMNS = ["fixed_xdot", "fixed_y", "xdot", "y", "theta", "p_c", "p_r", "next_xdot", "next_y", "mcot",
                "feasible", "job_id"]


def _row(i, **over):
    r = dict(ic_index=i, level=0.25, angle_index=i, xdot=2.0 + i / 10, y=1.3, theta=0.15, p_c=100.0, p_r=0.0,
             next_xdot=2.0, next_y=1.31, v_k=0.25, v_next=0.02, mcot=0.7 + i / 100, feasible=True, status="solved",
             message="optimum found", nit=12, nfev=48, solve_time=0.005, worker="host/node/1")
    r.update(over)
    return r


def test_migrations_from_empty(store):
    assert current_revision(store.engine) == head_revision(store.engine) == "0001"
    insp = inspect(store.engine)
    assert {"jobs", "fixed_points", "samples", "policies", "plans"} <= set(insp.get_table_names())
    assert "optimisation_table" in insp.get_view_names()
    # the ORM models and the migration describe the same columns
    for table in Base.metadata.sorted_tables:
        assert {c["name"] for c in insp.get_columns(table.name)} == {c.name for c in table.columns}, table.name


def test_view_columns(store):
    job = store.create_job(kind="optimise", parameters={}, n_total=1)
    fp = store.upsert_fixed_point(xdot=2.0, y=1.3, theta_star=0.16, mcot=0.75, params={"m": 80.0})
    store.upsert_samples(job_id=job["id"], fixed_point_id=fp, rows=[_row(0)])
    with store.engine.connect() as c:
        res = c.execute(text("SELECT * FROM optimisation_table"))
        assert list(res.keys()) == VIEW_COLUMNS
        row = res.one()
    assert row.fixed_xdot == 2.0 and row.theta == 0.15 and row.job_id == job["id"] and bool(row.feasible)


def test_upsert_is_idempotent(store):
    job = store.create_job(kind="optimise", parameters={"x": 1}, n_total=5)["id"]
    fp = store.upsert_fixed_point(xdot=3.0, y=1.5, theta_star=0.227, mcot=0.67, params={"m": 80.0})
    assert store.upsert_fixed_point(xdot=3.0, y=1.5, theta_star=0.227, mcot=0.67, params={"m": 80.0}) == fp
    rows = [_row(i) for i in range(5)]
    store.upsert_samples(job_id=job, fixed_point_id=fp, rows=rows)
    ids_before = [r["id"] for r in store.samples(job_id=job)]
    store.upsert_samples(job_id=job, fixed_point_id=fp, rows=rows)  # a retried task writes the same rows again
    assert store.count_samples(job_id=job) == 5
    assert [r["id"] for r in store.samples(job_id=job)] == ids_before
    # a later result for the same key replaces the row's values, still one row
    store.upsert_samples(job_id=job, fixed_point_id=fp, rows=[_row(2, feasible=False, status="infeasible", mcot=None)])
    assert store.count_samples(job_id=job) == 5
    assert store.count_samples(job_id=job, feasible=False) == 1
    assert store.refresh_job_counts(job) == (5, 1)
    j = store.get_job(job)
    assert (j["n_done"], j["n_failed"]) == (5, 1)


def test_fixed_points_are_keyed_by_model_parameters(store):
    a = store.upsert_fixed_point(xdot=2.0, y=1.3, theta_star=0.16, mcot=0.75, params={"m": 80.0, "k": 32000.0})
    b = store.upsert_fixed_point(xdot=2.0, y=1.3, theta_star=0.17, mcot=0.8, params={"m": 80.0, "k": 30000.0})
    assert a != b and len(store.fixed_points()) == 2


def test_jobs_lifecycle(store):
    j = store.create_job(kind="optimise", parameters={"a": [1, 2]}, n_total=3)
    assert j["status"] == "queued" and j["parameters"] == {"a": [1, 2]}
    assert store.claim_job(j["id"]) is True
    assert store.claim_job(j["id"]) is False  # only one process can take a queued job
    store.update_job(j["id"], status="completed", result={"ok": 1})
    j2 = store.get_job(j["id"])
    assert j2["status"] == "completed" and j2["finished_at"] is not None and j2["result"] == {"ok": 1}
    with pytest.raises(ValueError, match="unknown job status"):
        store.update_job(j["id"], status="done")
    with pytest.raises(StoreError, match="no job with id 999"):
        store.require_job(999)


def test_unmigrated_server_is_refused_with_advice(pg_database):
    with pytest.raises(StoreError, match="not migrated: run `hopper db upgrade"):
        Store(pg_database)


def test_unreachable_server_is_a_clear_error():
    with pytest.raises(StoreError, match="cannot open the database"):
        Store("postgresql+psycopg://postgres@127.0.0.1:1/nothing", migrate=True)
