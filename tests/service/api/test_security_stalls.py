"""Clients that hold connections without finishing them: stalled request bodies and readers that never
read a large answer, against a real uvicorn on 127.0.0.1 (raw sockets: an HTTP client library would
send its body at once). Before (4720097), 32 stalled bodies held every place in flight without end and
every other request, a token holder's too, was 503 while /health said 200."""

from __future__ import annotations

import socket
import time
from contextlib import contextmanager

import httpx

from service.cli.serve import proxy_options
from service.settings import Settings
from tests.service.api.conftest import serving as served

TOKEN = "u7Yq3vN1-kR8sW2xZp4LmT6bH9cJdFeG"
STALLED_POST = (b"POST /jobs/optimise HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                b"Content-Length: 1000\r\n%s\r\n{\"kind\"")


@contextmanager
def serving(settings: Settings):
    """The app under uvicorn on a free loopback port, with `hopper serve`'s proxy options; yields the port."""
    with served(settings, **proxy_options(settings)) as base:
        yield int(base.rsplit(":", 1)[1])


def stall(port: int, request: bytes, rcvbuf: int | None = None) -> socket.socket:
    s = socket.socket()
    if rcvbuf is not None:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    s.connect(("127.0.0.1", port))
    s.sendall(request)
    return s


def status_line(s: socket.socket, timeout: float) -> bytes:
    s.settimeout(timeout)
    try:
        return s.recv(4096).split(b"\r\n", 1)[0]
    except socket.timeout:
        return b"(no answer)"


def _settings(db_url, tmp_path, **kw) -> Settings:
    return Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, plan_rate_limit=None,
                    **kw)


def test_thirty_two_stalled_bodies_hold_no_place_in_flight_and_are_408_at_their_deadline(db_url, tmp_path):
    settings = _settings(db_url, tmp_path, api_token=TOKEN, body_timeout_seconds=3.0)
    assert settings.max_in_flight == 32  # the attack of the issue: as many stalled bodies as places
    with serving(settings) as port:
        stalled = [stall(port, STALLED_POST % b"") for _ in range(32)]
        try:
            time.sleep(0.5)  # every one is in, waiting for its body
            with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30.0) as c:
                assert c.get("/plans").status_code == 200  # was 503
                auth = {"Authorization": f"Bearer {TOKEN}"}
                r = c.post("/jobs/optimise", json={"nonsense": 1}, headers=auth)
                assert r.status_code == 422  # a token holder's write reached its route (was 503)
            answers = [status_line(s, timeout=30.0) for s in stalled]
        finally:
            for s in stalled:
                s.close()
    assert answers == [b"HTTP/1.1 408 Request Timeout"] * 32, answers[:3]


def test_one_remote_address_holds_at_most_its_share_and_the_token_and_others_pass(db_url, tmp_path):
    """Through a trusted proxy (127.0.0.1 here), X-Forwarded-For names the client: one address holding
    HOPPER_MAX_PER_CLIENT stalled bodies gets 503 for more; another address and the token are served."""
    settings = _settings(db_url, tmp_path, api_token=TOKEN, body_timeout_seconds=60.0, max_per_client=4,
                         trusted_proxies=["127.0.0.1"])
    attacker = b"X-Forwarded-For: 203.0.113.7\r\n"
    with serving(settings) as port:
        stalled = [stall(port, STALLED_POST % attacker) for _ in range(4)]
        try:
            time.sleep(0.5)
            with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30.0) as c:
                more = c.get("/plans", headers={"X-Forwarded-For": "203.0.113.7"})
                assert more.status_code == 503 and more.headers["retry-after"] == "1"
                assert "203.0.113.7" in more.json()["detail"] and "HOPPER_MAX_PER_CLIENT" in more.json()["detail"]
                assert c.get("/plans", headers={"X-Forwarded-For": "203.0.113.8"}).status_code == 200
                assert c.get("/plans", headers={"X-Forwarded-For": "203.0.113.7",
                                                "Authorization": f"Bearer {TOKEN}"}).status_code == 200
                assert c.get("/health", headers={"X-Forwarded-For": "203.0.113.7"}).status_code == 200
        finally:
            for s in stalled:
                s.close()


def test_readers_that_never_read_a_large_answer_hold_no_place_in_flight(db_url, tmp_path):
    """A 4.9 MB answer (the dashboard's plotly.min.js) to clients with a 4 KiB receive buffer that read
    nothing: the server's send blocks on each. With HOPPER_MAX_IN_FLIGHT=4 and 8 such readers the others
    are still served (before: the 4 first held the 4 places and everything else was 503)."""
    settings = _settings(db_url, tmp_path, max_in_flight=4)
    get = b"GET /static/plotly/plotly.min.js HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"
    with serving(settings) as port:
        readers = []
        try:
            for _ in range(8):  # one after another: each answer starts, then blocks on its socket
                readers.append(stall(port, get, rcvbuf=4096))
                time.sleep(0.3)
            with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30.0) as c:
                assert [c.get("/plans").status_code for _ in range(3)] == [200] * 3
            # and they are still held: nothing read, so no answer could have been sent whole
            assert all(status_line(s, timeout=5.0).startswith(b"HTTP/1.1 200") for s in readers)
        finally:
            for s in readers:
                s.close()
