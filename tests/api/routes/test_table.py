"""GET /health, /fixed-points, /samples, /samples.csv, /docs."""

import csv
import io

from tests.helpers import store_paper_table


def test_health(client):
    r = client.get("/health")
    assert r.status_code == 200 and r.json()["status"] == "ok" and r.json()["revision"] == "0002"


def test_samples_are_filtered_and_paginated(client):
    job = store_paper_table(client.app.state.context.store)
    fps = client.get("/fixed-points").json()
    assert len(fps) == 7 and {"xdot", "y", "theta_star", "mcot"} <= set(fps[0])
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


def test_openapi_is_complete(client):
    spec = client.get("/openapi.json").json()
    paths = set(spec["paths"])
    assert {"/plan", "/plans/{plan_id}", "/plans/{plan_id}/figure.png", "/health", "/jobs/optimise", "/jobs/train",
            "/jobs", "/jobs/{job_id}", "/fixed-points", "/samples", "/samples.csv", "/policies",
            "/policies/latest"} <= paths
    assert "PlanRequest" in spec["components"]["schemas"]
    assert client.get("/docs").status_code == 200
