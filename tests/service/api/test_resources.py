"""What an anonymous client on the loopback could do to the service before (issue 20), each now a
test: stalled CSV readers, a plan log that grows without bound, reads that cost unbounded CPU or
wait behind plans, bodies and paths that reached a parser unbounded, and what responses leaked.
(The Ray cluster's exposure is tested in tests/workers/test_raycluster.py.)"""

from __future__ import annotations

import json
import logging
import socket

import httpx
import numpy as np
import pytest

from service.settings import Settings
from tests.helpers import Threads, store_paper_table, wait_until
from tests.service.api.conftest import PLAN_CONFIG, serving

PLAN = {"start": [2.0, 1.3], "goal": [5.0, 1.3]}


def _stock(db_url, tmp_path, extra_rows: int = 0, policy: bool = True):
    """The paper's table and (policy) a policy; extra_rows synthetic rows besides (a table of that size)."""
    from db.records import JobKind, JobStatus
    from db.store import Store
    from workers.train import train_policy

    store = Store(db_url)
    store.migrate()
    store_paper_table(store)
    if policy:
        train_policy(store, config=PLAN_CONFIG, checkpoint_dir=tmp_path / "ck")
    if extra_rows:
        job = store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=extra_rows, status=JobStatus.COMPLETED)
        fp = store.fixed_points.list()[0].id
        rng = np.random.default_rng(0)
        x = rng.uniform(1, 2, size=(extra_rows, 2))
        for lo in range(0, extra_rows, 20_000):
            store.samples.upsert(job_id=job.id, fixed_point_id=fp, rows=[
                dict(ic_index=i, level=0.5, angle_index=0, xdot=x[i, 0], y=x[i, 1], theta=0.2, p_c=0.0, p_r=0.0,
                     next_xdot=x[i, 0], next_y=x[i, 1], v_k=0.5, v_next=0.01, step_mcot=0.3, feasible=True,
                     status="solved", message="synthetic", nit=1, nfev=1, solve_time=0.0, worker="test")
                for i in range(lo, min(lo + 20_000, extra_rows))])
    store.close()


@pytest.mark.slow
def test_fifteen_stalled_csv_readers_leave_the_api_answering(db_url, tmp_path):
    # Before: each export held a database session for its whole response; 15 readers that never read
    # took all 15 pooled connections, and /health, /plans/1, /policies answered 500 after 30 s.
    from service.api.app import create_app

    _stock(db_url, tmp_path, extra_rows=100_000)
    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, plan_rate_limit=None)
    app = create_app(settings)
    with serving(settings, app) as base:
        exports = app.state.context.exports
        port = int(base.rsplit(":", 1)[1])
        readers = []
        for _ in range(15):
            s = socket.socket()
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a reader that takes in almost nothing
            s.connect(("127.0.0.1", port))
            s.sendall(b"GET /samples.csv HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            readers.append(s)
        try:
            held = lambda: exports._value == 0  # every export slot taken by a stalled reader
            wait_until(held, "the stalled readers' exports")
            with httpx.Client(base_url=base, timeout=60.0) as c:
                # answered (not 500 after 30 s) while the stalled readers held every export slot
                for _ in range(3):
                    health = c.get("/health")
                    plan = c.post("/plan", json={**PLAN, "time_budget_ms": 500})
                    page = c.get("/samples", params={"limit": 100})
                    assert health.status_code == 200
                    assert plan.status_code == 200  # answered (found, or its budget spent on a loaded machine)
                    assert page.status_code == 200 and page.json()["total"] == 100_735
                    assert c.get(f"/plans/{plan.json()['id']}").status_code == 200
                    assert held()
                busy = c.get("/samples.csv")  # every export slot is held by a stalled reader
                assert busy.status_code == 503 and busy.headers["retry-after"] == "1"
                assert "HOPPER_MAX_EXPORTS" in busy.json()["detail"]
        finally:
            for s in readers:
                s.close()
        with httpx.Client(base_url=base, timeout=60.0) as c:  # the slots come back when the readers go
            r = wait_until(lambda: (r := c.get("/samples.csv", params={"job_id": 1})).status_code != 503 and r,
                           "an export slot back", timeout=120, every=0.5)
            assert r.status_code == 200 and r.text.count("\n") == 736  # header + the paper's 735 rows


@pytest.mark.slow
def test_health_answers_at_once_while_forty_plans_wait_for_their_turn(db_url, tmp_path):
    # Before: 40 plans were let in (the cap was 64), 38 of them waited for a turn holding 38 of the 40
    # worker threads, and /health took 2.4 s. Now the cap (32) is below the threads, waiting plans hold
    # none, the 8 beyond the cap are refused at once (503, Retry-After), and /health needs no thread.
    from service.api.app import create_app

    _stock(db_url, tmp_path)
    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, plan_rate_limit=None)
    app = create_app(settings)
    with serving(settings, app) as base:
        slots = app.state.context.gate.slots
        hard = {"start": [2.0, 1.3], "goal": [6.5, 1.9], "max_nodes": 10_000, "time_budget_ms": 3000, "planner": "rrt"}
        answers = []

        def ask():
            with httpx.Client(base_url=base, timeout=300.0) as c:
                answers.append(c.post("/plan", json=hard).status_code)

        load = Threads(ask, 40)
        # the load is in: every computing slot planning, and plans waiting for a turn (holding no thread)
        loaded = lambda: slots.held == slots.total and slots.waiting >= 10
        wait_until(loaded, "the forty plans in, waiting for their turn")
        with httpx.Client(base_url=base, timeout=60.0) as c:
            for _ in range(5):
                assert c.get("/health").status_code == 200
                assert loaded()  # answered while the plans still held every slot and waited for theirs
            stats = c.get("/stats")
            assert stats.status_code in (200, 503) and loaded()  # answered or refused, not after the load
        load.join(timeout=600)
        assert set(answers) <= {200, 503} and answers.count(200) >= 30  # within budget, or refused at once


def test_a_plan_stores_its_tree_only_when_asked_and_says_who_asked(make_client, trained):
    c = make_client(api_token="tok", plan_log_max=5)
    store = c.app.state.context.store
    anonymous = c.post("/plan", json=PLAN).json()
    operator = c.post("/plan", json={**PLAN, "include_tree": True}, headers={"Authorization": "Bearer tok"}).json()
    a, o = store.plans.get(anonymous["id"]), store.plans.get(operator["id"])
    assert a.result["tree"] is None and len(json.dumps(a.result)) < 20_000  # was 1.96 MB with a 10,000-node tree
    assert len(o.result["tree"]) == operator["tree_size"] and (a.anonymous, o.anonymous) == (True, False)
    for _ in range(8):
        c.post("/plan", json=PLAN)
    assert store.plans.count() == 5 + 1  # the newest 5 anonymous, and the operator's


def test_anonymous_plans_are_rate_limited_per_client_and_the_token_is_not(make_client, trained):
    c = make_client(api_token="tok", plan_rate_limit="3/minute")
    assert [c.post("/plan", json=PLAN).status_code for _ in range(3)] == [200] * 3
    r = c.post("/plan", json=PLAN)
    # the window slides: once this minute's window ends, its 3 plans must weigh down to 2 (20 s more) before
    # a place is free, so Retry-After is at most 60 + 20 s (it is the time the limit will let the next in)
    assert r.status_code == 429 and 1 <= int(r.headers["retry-after"]) <= 80 and "3 per 1 minute" in r.json()["detail"]
    assert c.post("/plan", json=PLAN, headers={"Authorization": "Bearer tok"}).status_code == 200
    assert c.get("/openapi.json").json()["paths"]["/plan"]["post"]["responses"]["429"]


def test_figures_are_drawn_once_and_animations_capped(make_client, trained, monkeypatch):
    from service.figures import execution_figure, hopper_animation, plan_figure

    c = make_client()
    plan = c.post("/plan", json={**PLAN, "planner": "rrt-robust"}).json()
    ex = c.post(f"/plans/{plan['id']}/executions", json={"trials": 2, "plant": "fast"}).json()
    drawn = []
    real_png, real_gif = plan_figure.plan_figure_png, execution_figure.animation_gif
    monkeypatch.setattr(plan_figure, "plan_figure_png", lambda *a, **k: drawn.append("plan") or real_png(*a, **k))
    monkeypatch.setattr(execution_figure, "animation_gif", lambda *a, **k: drawn.append("gif") or real_gif(*a, **k))
    for _ in range(3):
        assert c.get(f"/plans/{plan['id']}/figure.png").status_code == 200
        assert c.get(f"/executions/{ex['id']}/animation.gif").status_code == 200
    assert drawn == ["plan", "gif"]  # the rows never change: each is drawn once
    # a trial of many steps is drawn in at most MAX_FRAMES frames
    from PIL import Image
    import io

    trial = ex["trials"][0]
    long = {**trial, "records": trial["records"] * 12}
    from service.planning.execution import Trial

    gif = real_gif(Trial.model_validate(long), (2.0, 1.3))
    assert Image.open(io.BytesIO(gif)).n_frames <= hopper_animation.MAX_FRAMES


def test_the_in_flight_cap_never_exceeds_the_worker_threads():
    from pydantic import ValidationError

    assert Settings().max_in_flight <= 40
    with pytest.raises(ValidationError, match="max_in_flight"):
        Settings(max_in_flight=64)


def test_deep_json_and_absurd_ids_are_refused_before_parsing_and_log_nothing(client, caplog):
    caplog.set_level(logging.DEBUG)
    deep = "[" * 900 + "]" * 900
    r = client.post("/plan", content=deep, headers={"content-type": "application/json"})
    assert r.status_code == 422 and "nests deeper than 32 levels" in r.json()["detail"][0]["msg"]
    body = {"start": [2, 1.3], "goal": [5, 1.3], "extra": {"a": [[[[[[[[[[[[1]]]]]]]]]]]]}}
    assert client.post("/plan", json=body).status_code == 422  # shallow enough: the model refuses the field
    for path in ("/plans/" + "9" * 5000, "/jobs/" + "1" * 11, "/executions/" + "7" * 4400 + "/figure.png"):
        assert client.get(path).status_code == 404, path
    assert client.get("/plans/2147483648").status_code == 422  # 10 digits, beyond the store's integers
    assert len([r for r in caplog.records if r.levelno >= logging.WARNING]) == 0


def test_no_response_reflects_a_made_up_host(make_client):
    c = make_client()
    evil = c.get("/jobs/", headers={"Host": "attacker.example"}, follow_redirects=False)
    assert evil.status_code == 400 and "attacker.example" not in json.dumps(dict(evil.headers))
    ok = c.get("/jobs/", headers={"Host": "localhost:8000"}, follow_redirects=False)
    assert ok.status_code == 307 and ok.headers["location"].startswith("http://localhost:8000/jobs")
    wide = make_client(allowed_hosts=["api.example.org"])
    assert wide.get("/health", headers={"Host": "api.example.org"}).status_code == 200
    assert wide.get("/health", headers={"Host": "localhost"}).status_code == 400


def test_no_server_path_or_database_user_in_a_response(make_client, trained, monkeypatch):
    from sqlalchemy.exc import OperationalError

    c = make_client()
    policies = c.get("/policies").json()["items"]
    assert policies and all("path" not in p for p in policies)
    assert "path" not in c.get(f"/policies/{policies[0]['id']}").json()
    job = c.post("/jobs/train", json={"epochs": 1, "ensemble": 1}).json()["job_id"]
    shown = c.get(f"/jobs/{job}").json()
    assert "checkpoint_dir" not in shown["parameters"] and "checkpoint_dir" not in json.dumps(c.get("/jobs").json())
    store = c.app.state.context.store

    class Down:
        """A session whose server has gone away (the driver's own error, with the server's words)."""

        def execute(self, *a, **k):
            raise OperationalError("SELECT 1", {}, Exception("server closed the connection unexpectedly"))

        scalars = scalar = execute

        def commit(self):
            pass

        rollback = close = commit

    store.tx.retry_seconds = 0
    monkeypatch.setattr(store.tx, "_session", Down)
    r = c.get("/jobs")
    assert r.status_code == 503 and r.headers["retry-after"] == "1"
    detail = r.json()["detail"]
    assert detail.startswith("cannot ") and "@" not in detail and "server closed" not in detail
    assert f"{store.url.username}@" not in detail and str(store.url.database) not in detail  # no user, no database name


def test_the_image_keeps_its_build_argument_an_argument():
    from tests.conftest import REPO

    lines = [ln.strip() for ln in (REPO / "Dockerfile").read_text().splitlines()]
    assert not any(ln.startswith("ENV") and "PIP_EXTRA_INDEX_URL" in ln for ln in lines)
