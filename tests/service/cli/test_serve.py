"""`hopper serve` as a user runs it: with several worker processes a clean shutdown (SIGTERM) loses no
plan from the log; and it will not serve a non-loopback address without the token."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import httpx
import pytest

from db.store import Store
from tests.helpers import store_paper_table, wait_served, wait_until
from tests.pgcluster import free_port
from workers.train import TrainConfig, train_policy

HOPPER = str(Path(sys.executable).parent / "hopper")


@pytest.mark.slow
def test_plans_answered_before_a_sigterm_are_every_one_in_the_log(db_url, tmp_path):
    store = Store(db_url)
    store.migrate()
    store_paper_table(store)
    train_policy(store, config=TrainConfig(epochs=300, lbfgs_iterations=200, ensemble=1,
                                           validation_points=((3.5, 1.3),)), checkpoint_dir=tmp_path / "ck")
    port = free_port()
    env = {**os.environ, "HOPPER_RUN_JOBS": "false", "HOPPER_PLAN_RATE_LIMIT": "none"}
    server = subprocess.Popen([HOPPER, "serve", "--port", str(port), "--workers", "2", "--db", db_url], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    base = f"http://127.0.0.1:{port}"
    answered, stop = [], threading.Event()
    try:
        wait_served(base, server, timeout=180)  # a deadline against a hang: under a load of 30 a start took over 60 s

        def plans(k):
            with httpx.Client(base_url=base, timeout=30) as c:
                i = 0
                while not stop.is_set():
                    i += 1
                    try:
                        r = c.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 1000 * k + i})
                    except httpx.TransportError:
                        return  # the server went away: this request was never answered
                    if r.status_code == 200:
                        answered.append(r.json()["id"])

        threads = [threading.Thread(target=plans, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        # (a deadline: a server that stops answering fails the test instead of hanging the suite)
        wait_until(lambda: len(answered) >= 12 or server.poll() is not None, "12 plans answered", timeout=300)
        assert server.poll() is None, server.stderr.read()[-2000:]
        server.send_signal(signal.SIGTERM)  # while plans are in flight
        server.wait(timeout=60)
        stop.set()
        for t in threads:
            t.join(timeout=30)
        assert not any(t.is_alive() for t in threads), "a client thread was still waiting 30 s after the server left"
    finally:
        stop.set()
        if server.poll() is None:
            server.kill()
    assert server.returncode == 0, server.stderr.read()[-2000:]
    logged = {p.id for p in store.plans.list(limit=100_000)}
    assert len(answered) >= 12 and set(answered) <= logged  # every plan answered is in the log
    assert len(logged) == len(answered), (len(logged), len(answered))  # and none logged that was not answered
    store.close()


def test_serve_refuses_a_public_address_without_the_token(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("HOPPER_")}
    db = f"sqlite:///{tmp_path / 'h.db'}"
    r = subprocess.run([HOPPER, "serve", "--host", "0.0.0.0", "--port", "0", "--db", db], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "refusing to serve on 0.0.0.0 without HOPPER_API_TOKEN" in r.stderr, r.stderr
    assert "HOPPER_ALLOW_ANONYMOUS=true" in r.stderr
    from service.cli.serve import is_loopback

    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.1.2.3")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.0.0.5") and not is_loopback("api.example")
