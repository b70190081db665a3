"""Two API processes on one store count one client together (issue 28: counted per process, `hopper
serve --workers 2` let 6 plans through a 3-per-minute limit, and one address hold twice
HOPPER_MAX_PER_CLIENT). Here the two processes are two apps, each under its own uvicorn on its own
port and the same database: which process a request reaches is chosen by the test, not by the
kernel's accept (tests/service/cli/test_security_serve.py runs the real `hopper serve --workers 2`)."""

from __future__ import annotations

from contextlib import ExitStack

import httpx

from service.cli.serve import proxy_options
from service.settings import Settings
from tests.helpers import wait_until
from tests.service.api.conftest import serving
from tests.service.api.test_security_stalls import STALLED_POST, stall, status_line

STRANGER = {"X-Forwarded-For": "203.0.113.5"}


def _two_processes(stack: ExitStack, db_url, tmp_path, **kw) -> list[str]:
    """Two apps on db_url behind a trusted proxy (127.0.0.1): their base URLs."""
    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False,
                        trusted_proxies=["127.0.0.1"], allow_anonymous=True, **kw)
    return [stack.enter_context(serving(settings, **proxy_options(settings))) for _ in range(2)]


def test_two_processes_let_one_stranger_through_the_rate_limit_once(db_url, tmp_path):
    """3 /control calls to each process under a 3-per-minute limit: 3 pass (422, the empty body is
    refused after the limit's check), 3 are 429. Counted per process, all 6 passed."""
    with ExitStack() as stack:
        bases = _two_processes(stack, db_url, tmp_path, plan_rate_limit="3/minute")
        codes = [httpx.post(f"{base}/control", json={}, headers=STRANGER).status_code
                 for base in bases for _ in range(3)]
    assert sorted(codes) == [422] * 3 + [429] * 3, codes


def test_two_processes_let_one_address_hold_its_cap_once(db_url, tmp_path):
    """HOPPER_MAX_PER_CLIENT=4: 3 stalled bodies held by each process, then one more request to each.
    Counted in the store, the second process held only 1 of its 3 and both further requests are 503;
    counted per process, each held 3 and let the fourth in. Once the bodies go, the places come back."""
    with ExitStack() as stack:
        bases = _two_processes(stack, db_url, tmp_path, plan_rate_limit=None, max_per_client=4,
                               body_timeout_seconds=120)
        ports = [int(b.rsplit(":", 1)[1]) for b in bases]
        stalled = []
        try:
            for port in ports:
                stalled += [stall(port, STALLED_POST % b"X-Forwarded-For: 203.0.113.5\r\n") for _ in range(3)]
            answers = [status_line(s, timeout=2.0) for s in stalled]
            more = [httpx.get(f"{base}/plans", headers=STRANGER, timeout=30) for base in bases]
            other = httpx.get(f"{bases[1]}/plans", headers={"X-Forwarded-For": "203.0.113.6"}, timeout=30)
        finally:
            for s in stalled:
                s.close()
        assert answers.count(b"(no answer)") == 4 and answers.count(b"HTTP/1.1 503 Service Unavailable") == 2, answers
        assert [r.status_code for r in more] == [503, 503] and "HOPPER_MAX_PER_CLIENT" in more[0].json()["detail"]
        assert other.status_code == 200  # another address has places of its own
        # (a deadline against a leaked place, not a speed: each process gives its places back as the bodies fail)
        wait_until(lambda: all(httpx.get(f"{b}/plans", headers=STRANGER, timeout=30).status_code == 200 for b in bases),
                   "the address served again once its stalled bodies went", timeout=60)
