"""`hopper serve` as a user runs it: a token that is no secret is refused with the way to make one, and
X-Forwarded-For is believed only from the proxies the operator names (uvicorn's default believed any
local client, which could then choose the address it was rate-limited as)."""

from __future__ import annotations

import os
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest

from service.cli.serve import check_token, proxy_options
from service.settings import Settings, weak_token_reason
from service.usecases.errors import InvalidRequest
from tests.helpers import served
from tests.pgcluster import free_port

HOPPER = str(Path(sys.executable).parent / "hopper")
MAKE = 'python -c "import secrets; print(secrets.token_urlsafe(32))"'


def _env(**extra) -> dict:
    return {**{k: v for k, v in os.environ.items() if not k.startswith("HOPPER_")}, **extra}


@pytest.mark.parametrize("token,why", [("change-me", "placeholder"), ("   ", "empty"), ("", "empty"),
                                       ("s3cret-but-short", "fewer than 22"), ("a" * 40, "repeats")])
def test_serve_refuses_a_token_that_is_no_secret_and_says_how_to_make_one(tmp_path, token, why):
    r = subprocess.run([HOPPER, "serve", "--port", "0", "--db", f"sqlite:///{tmp_path / 'h.db'}"],
                       env=_env(HOPPER_API_TOKEN=token), capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and why in r.stderr and MAKE in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_a_made_token_is_accepted():
    import secrets

    for _ in range(20):
        token = secrets.token_urlsafe(32)
        assert weak_token_reason(token) is None
        check_token(Settings(database_url="sqlite://", api_token=token))
    with pytest.raises(InvalidRequest, match="placeholder"):
        check_token(Settings(database_url="sqlite://", api_token="change-me"))


def test_forwarded_headers_are_believed_only_from_configured_proxies():
    assert proxy_options(Settings(database_url="sqlite://")) == {"proxy_headers": False}
    assert proxy_options(Settings(database_url="sqlite://", trusted_proxies="10.0.0.2, 10.0.0.3")) == {
        "proxy_headers": True, "forwarded_allow_ips": "10.0.0.2,10.0.0.3"}


@contextmanager
def hopper_serve(tmp_path, *, db_url: str | None = None, workers: int = 1, **env):
    """`hopper serve --workers N` on db_url (a fresh SQLite store in tmp_path by default), until the block ends."""
    port = free_port()
    with served([HOPPER, "serve", "--port", str(port), "--workers", str(workers),
                 "--db", db_url or f"sqlite:///{tmp_path / 'h.db'}"], port, timeout=180,
                env=_env(HOPPER_RUN_JOBS="false", **env), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                text=True) as base:
        yield base


def test_a_local_client_cannot_name_the_address_it_is_limited_as_nor_is_it_limited(tmp_path):
    """On 4720097 a local client was limited (the third /control was 429) unless it sent X-Forwarded-For,
    which uvicorn believed from 127.0.0.1: a new address per request, and no limit at all."""
    with hopper_serve(tmp_path, HOPPER_PLAN_RATE_LIMIT="1/minute") as base, httpx.Client(base_url=base) as c:
        spoofed = [c.post("/control", json={}, headers={"X-Forwarded-For": "203.0.113.5"}).status_code
                   for _ in range(3)]
        plain = [c.post("/control", json={}).status_code for _ in range(3)]
    assert spoofed == plain == [422] * 3  # the body is refused (422); the limit did not apply (no 429)


def test_behind_a_configured_proxy_the_forwarded_client_is_the_one_limited(tmp_path):
    with hopper_serve(tmp_path, HOPPER_PLAN_RATE_LIMIT="1/minute", HOPPER_TRUSTED_PROXIES="127.0.0.1",
                      HOPPER_ALLOW_ANONYMOUS="true") as base, httpx.Client(base_url=base) as c:
        first = [c.post("/control", json={}, headers={"X-Forwarded-For": "203.0.113.5"}).status_code
                 for _ in range(2)]
        other = c.post("/control", json={}, headers={"X-Forwarded-For": "203.0.113.6"}).status_code
    assert first == [422, 429] and other == 422


@contextmanager
def served_with_a_policy(db_url, tmp_path, workers: int, **env):
    """`hopper serve --workers N` on db_url, which holds the paper's table and a policy trained on it."""
    from db.store import Store
    from tests.helpers import store_paper_table
    from workers.train import TrainConfig, train_policy

    store = Store(db_url)
    store.migrate()
    store_paper_table(store)
    train_policy(store, config=TrainConfig(epochs=300, lbfgs_iterations=200, ensemble=1,
                                           validation_points=((3.5, 1.3),)), checkpoint_dir=tmp_path / "ck")
    store.close()
    with hopper_serve(tmp_path, db_url=db_url, workers=workers, **env) as base:
        yield base


@pytest.mark.slow
def test_two_worker_processes_let_exactly_the_limit_of_plans_through(db_url, tmp_path):
    """A stranger (behind the configured proxy) sends 12 plans at once, each on a connection of its own so
    that both worker processes take some. On 4720097 each process counted its own window: 6 of 12
    passed a 3-per-minute limit. Counted in the store, 3 pass and 9 are 429."""
    from concurrent.futures import ThreadPoolExecutor

    with served_with_a_policy(db_url, tmp_path, workers=2, HOPPER_PLAN_RATE_LIMIT="3/minute",
                              HOPPER_TRUSTED_PROXIES="127.0.0.1", HOPPER_ALLOW_ANONYMOUS="true") as base:
        def plan(seed: int) -> int:
            with httpx.Client(base_url=base, timeout=60) as c:  # a connection of its own
                return c.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": seed},
                              headers={"X-Forwarded-For": "203.0.113.5", "Connection": "close"}).status_code

        with ThreadPoolExecutor(12) as pool:
            codes = list(pool.map(plan, range(12)))
        # a request from this machine itself is not limited at all
        with httpx.Client(base_url=base, timeout=60) as c:
            local = c.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 99}).status_code
    assert sorted(codes) == [200] * 3 + [429] * 9, codes
    assert local == 200


@pytest.mark.slow
def test_two_worker_processes_let_one_address_hold_exactly_its_cap(db_url, tmp_path):
    """A stranger (behind the configured proxy) opens 8 stalled POSTs, each on a connection of its own so
    that both worker processes take some, with HOPPER_MAX_PER_CLIENT=4. Counted per process (before),
    each process let 4 in: up to 8 held. Counted in the store, 4 are held and 4 are refused 503 at once;
    once the 4 go, the address is served again (its places given back)."""
    from urllib.parse import urlsplit

    from tests.helpers import wait_until
    from tests.service.api.test_security_stalls import STALLED_POST, stall, status_line

    attacker = {"X-Forwarded-For": "203.0.113.7"}
    with hopper_serve(tmp_path, db_url=db_url, workers=2, HOPPER_MAX_PER_CLIENT="4", HOPPER_BODY_TIMEOUT_SECONDS="120",
                      HOPPER_TRUSTED_PROXIES="127.0.0.1") as base:
        port = urlsplit(base).port
        stalled = [stall(port, STALLED_POST % b"X-Forwarded-For: 203.0.113.7\r\n") for _ in range(8)]
        try:
            answers = [status_line(s, timeout=3.0) for s in stalled]
            with httpx.Client(base_url=base, timeout=30) as c:
                other = c.get("/plans", headers={"X-Forwarded-For": "203.0.113.8"}).status_code
        finally:
            for s in stalled:
                s.close()
        refused = [a for a in answers if a == b"HTTP/1.1 503 Service Unavailable"]
        assert len(refused) == 4 and answers.count(b"(no answer)") == 4, answers
        assert other == 200
        with httpx.Client(base_url=base, timeout=30) as c:
            # (a deadline against a leaked place, not a speed: each process gives its places back as the bodies fail)
            wait_until(lambda: all(c.get("/plans", headers={**attacker, "Connection": "close"}).status_code == 200
                                   for _ in range(6)), "the address served again once its stalled bodies went",
                       timeout=60)
