"""GET /health, /fixed-points(/{id}), /samples, /samples.csv, /jobs/{id}/samples.csv, /policies/{id}, /docs."""

import csv
import io

from tests.helpers import store_paper_table


def test_health_reads_no_table_and_stats_count_them(client):
    from sqlalchemy import event

    from service import __version__

    store = client.app.state.context.store
    store_paper_table(store)

    # every statement sent to the database and every connection taken from the pool, whichever way
    touched = []
    statement = lambda conn, cursor, sql, *a: touched.append(sql)
    checkout = lambda dbapi_conn, record, proxy: touched.append("pool checkout")
    event.listen(store.engine, "before_cursor_execute", statement)
    event.listen(store.engine.pool, "checkout", checkout)
    try:
        r = client.get("/health")
        assert touched == [], touched
        client.get("/stats")  # (the listeners do see a request that reads the store)
        assert touched
    finally:
        event.remove(store.engine, "before_cursor_execute", statement)
        event.remove(store.engine.pool, "checkout", checkout)
    assert r.status_code == 200 and r.json() == {"status": "ok", "version": __version__,
                                                 "database": store.dialect, "revision": "0017"}
    st = client.get("/stats").json()
    assert st["samples"] == 735 and st["feasible_samples"] == 668 and st["jobs_by_status"] == {"completed": 1}
    assert "url" not in st and st["latest_policy_id"] is None


def test_samples_are_filtered_and_paginated(client):
    job = store_paper_table(client.app.state.context.store)
    fps = client.get("/fixed-points").json()
    assert len(fps) == 7 and {"xdot", "y", "theta_star", "cycle_mcot"} <= set(fps[0])
    page = client.get("/samples", params={"job_id": job, "limit": 100, "offset": 700}).json()
    assert page["total"] == 735 and len(page["items"]) == 35
    infeasible = client.get("/samples", params={"feasible": False, "limit": 1000}).json()
    assert infeasible["total"] == 67 and not any(r["feasible"] for r in infeasible["items"])
    one_fp = client.get("/samples", params={"fixed_point_id": fps[0]["id"], "limit": 1000}).json()
    assert one_fp["total"] == 105
    assert client.get("/samples", params={"limit": 1001}).status_code == 422
    text = client.get("/samples.csv", params={"job_id": job}).text
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == 735 and rows[0]["fixed_xdot"] == "2.0"


def test_samples_in_each_order_are_the_whole_table_sorted_pages_that_join_up(client):
    store_paper_table(client.app.state.context.store)
    everything = client.get("/samples", params={"limit": 1000}).json()["items"]
    assert [r["id"] for r in everything] == sorted(r["id"] for r in everything)  # the key order, as stored
    for order, col in (("mcot", "step_mcot"), ("-mcot", "step_mcot"), ("solve_time", "solve_time"),
                       ("-v_next", "v_next")):
        pages = [client.get("/samples", params={"order": order, "limit": 100, "offset": o}).json()["items"]
                 for o in range(0, 800, 100)]
        rows = [r for p in pages for r in p]
        assert len(rows) == 735 and len({r["id"] for r in rows}) == 735  # no row twice, none left out
        have = [r for r in rows if r[col] is not None]
        assert rows[:len(have)] == have  # rows without the value come last
        desc = order.startswith("-")
        # ties broken by the id: the same total order the independent sort gives
        assert [r["id"] for r in have] == [r["id"] for r in sorted(have, key=lambda r: ((-r[col] if desc else r[col]), r["id"]))]
    best = client.get("/samples", params={"order": "mcot", "feasible": True, "limit": 1}).json()["items"][0]
    assert best["step_mcot"] == min(r["step_mcot"] for r in everything if r["feasible"])
    r = client.get("/samples", params={"order": "cost"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "order"]


def test_samples_filters_rows_and_routes_of_one_thing(client):
    job = store_paper_table(client.app.state.context.store)
    q = {"fixed_xdot": 3.0, "fixed_y": 1.5, "level": 0}
    page = client.get("/samples", params=q).json()
    assert page["total"] == 21 and all((r["fixed_xdot"], r["fixed_y"], r["level"]) == (3.0, 1.5, 0) for r in page["items"])
    assert {"step_mcot", "v_k", "v_next", "status"} <= set(page["items"][0])
    for path in ("/samples.csv", f"/jobs/{job}/samples.csv"):
        r = client.get(path, params=q)
        assert r.status_code == 200 and len(list(csv.DictReader(io.StringIO(r.text)))) == 21, path
    r = client.get(f"/jobs/{job}/samples.csv", params={"feasible": False})
    assert len(list(csv.DictReader(io.StringIO(r.text)))) == 67
    assert f'job-{job}-samples.csv' in r.headers["content-disposition"]
    # unknown things are 404, half a coordinate pair 422, never an empty 200
    assert client.get(f"/jobs/{job + 1}/samples.csv").status_code == 404
    assert client.get("/samples", params={"fixed_xdot": 3.6, "fixed_y": 1.5}).status_code == 404
    r = client.get("/samples", params={"fixed_xdot": 3.0})
    assert r.status_code == 422 and "give both or neither" in str(r.json()["detail"])
    fp = page["items"][0]["fixed_point_id"]
    assert client.get(f"/fixed-points/{fp}").json()["xdot"] == 3.0
    assert client.get("/fixed-points/99999").status_code == 404


def test_policies_by_id(client, trained):
    p = client.get(f"/policies/{trained.policy_id}").json()
    assert p["id"] == trained.policy_id and p["trained_on"] and p["train_job_id"] is None
    assert client.get("/policies/latest").json() == p
    assert client.get("/policies/99999").status_code == 404


def test_openapi_is_complete(client):
    spec = client.get("/openapi.json").json()
    import importlib
    import pkgutil
    import re

    from fastapi import APIRouter
    from fastapi.routing import APIRoute

    import service.api.routes

    paths = set(spec["paths"])
    # every route of every router in service/api/routes/ (the API, not the dashboard's pages) is
    # documented, and no other: a router left out of the app, or a route hidden, shows here
    served = set()
    for m in pkgutil.iter_modules(service.api.routes.__path__):
        for obj in vars(importlib.import_module(f"service.api.routes.{m.name}")).values():
            if isinstance(obj, APIRouter) and obj.include_in_schema:
                # ({job_id:id}: a path convertor, which the document leaves out)
                served |= {re.sub(r"\{(\w+):\w+\}", r"{\1}", r.path) for r in obj.routes
                           if isinstance(r, APIRoute) and r.include_in_schema}
    assert paths == served, (paths - served, served - paths)
    assert {"/plan", "/control", "/benchmarks", "/executions", "/jobs/funnels", "/jobs/{job_id}/resume",
            "/policies/{policy_id}/funnels", "/jobs/{job_id}/samples.csv"} <= paths  # (the routes are found)
    assert "PlanRequest" in spec["components"]["schemas"]
    assert client.get("/docs").status_code == 200
