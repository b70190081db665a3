"""Work whose client has gone is stopped (issue 28: a benchmark kept both computing slots for 18 s after
its client disconnected). The REST API watches a computing request's connection; once the client has
gone, the benchmark's runs, an execution's trials and a plan's search end, and the slot is free."""

from __future__ import annotations

import json
import socket
import time
from urllib.parse import urlsplit

import httpx
import pytest

from db.records import JobKind
from service.api.app import create_app
from service.settings import Settings
from service.usecases.benchmarks import SCENARIO_NAMES
from tests.helpers import store_paper_table, wait_until
from tests.service.api.conftest import PLAN_CONFIG, serving
from workers.train import train_policy

#: 200 runs of SST, which improves its plan until the whole budget is spent: 2,000 s of planning
LONG_BENCHMARK = {"planners": ["sst"], "scenarios": SCENARIO_NAMES, "seeds": 50, "max_nodes": 10_000,
                  "time_budget_ms": 10_000}


def _send_and_leave(base: str, path: str, body: dict) -> socket.socket:
    """A client that sends a POST and will not wait for its answer (the caller closes the socket)."""
    url = urlsplit(base)
    raw = json.dumps(body).encode()
    sock = socket.create_connection((url.hostname, url.port), timeout=30)
    sock.sendall(f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                 f"Content-Length: {len(raw)}\r\n\r\n".encode() + raw)
    return sock


@pytest.mark.slow
def test_a_benchmark_whose_client_disconnected_frees_its_slot(db_url, tmp_path):
    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, plan_rate_limit=None,
                        max_benchmark_seconds=2000)  # (allowed here: what is tested is the client going)
    app = create_app(settings)
    with serving(settings, app) as base:
        store = app.state.context.store
        store_paper_table(store)
        train_policy(store, config=PLAN_CONFIG, checkpoint_dir=tmp_path / "ck")
        slots = app.state.context.gate.slots
        sock = _send_and_leave(base, "/benchmarks", LONG_BENCHMARK)
        wait_until(lambda: slots.held == 1 and store.plans.count() >= 1, "the benchmark's first run done")
        sock.close()  # the client has gone
        # (a deadline far below the benchmark's 2,000 s, not a speed: the slot is free once its run under way ends)
        wait_until(lambda: slots.held == 0, "the gone client's slot freed", timeout=120)
        assert store.benchmarks.list() == []  # nothing stored of a benchmark no one will read
        assert store.plans.count() < 200  # its runs stopped
        runs = store.plans.count()
        plan = httpx.post(f"{base}/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 1}, timeout=60)
        assert plan.status_code == 200 and store.plans.count() == runs + 1  # and no run was started since



@pytest.mark.slow
def test_an_execution_in_the_request_whose_client_disconnected_frees_its_slot(db_url, tmp_path):
    """POST /plans/{id}/executions answered in the request: 1,000 online-replan trials on the reference plant
    (thousands of steps at tens of ms each: minutes), its client gone once they are under way. The slot is
    free once the trial under way ends; nothing is stored, and no job is queued in its place."""
    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, plan_rate_limit=None,
                        sync_execution_steps=1_000_000, sync_execution_seconds=2000)  # all of it in the request
    app = create_app(settings)
    with serving(settings, app) as base:
        store = app.state.context.store
        store_paper_table(store)
        train_policy(store, config=PLAN_CONFIG, checkpoint_dir=tmp_path / "ck")
        plan = httpx.post(f"{base}/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 1,
                                                "planner": "rrt-robust"}, timeout=60).json()
        assert plan["found"], plan
        slots = app.state.context.gate.slots
        sock = _send_and_leave(base, f"/plans/{plan['id']}/executions",
                               {"controller": "online-replan", "trials": 1000, "push_sigma": 0.3})
        wait_until(lambda: slots.held == 1, "the execution under way")
        time.sleep(1.0)  # its first trials under way (what is tested is a stop mid-execution)
        sock.close()  # the client has gone
        # (a deadline far below the trials' minutes, not a speed: the slot is free once the trial under way ends)
        wait_until(lambda: slots.held == 0, "the gone client's slot freed", timeout=120)
        assert store.executions.count() == 0 and store.jobs.count(kind=JobKind.EXECUTE) == 0
