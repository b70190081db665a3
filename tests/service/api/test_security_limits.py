"""Who is limited: an anonymous client on another machine. Its plans are rate-limited, cut to a smaller
ceiling and given all but one computing slot; a token holder, a robot's /control and a researcher's
script on the server's own machine are not held back by it."""

from __future__ import annotations

import asyncio
import ipaddress
import socket
import threading
import time
from types import SimpleNamespace

import pytest
from starlette.requests import Request

from service.api.access import is_this_machine, machine_addresses
from service.api.deps import in_turn
from service.settings import Settings
from service.usecases.errors import Unavailable
from service.usecases.gate import ComputeGate, Turn, anonymous_slots
from service.usecases.plans import anonymous_ceiling, plan_request
from tests.service.api.conftest import clients_on

TOKEN = "u7Yq3vN1-kR8sW2xZp4LmT6bH9cJdFeG"
REMOTE = ("203.0.113.5", 40000)
LOCAL = ("127.0.0.1", 40000)


@pytest.fixture
def client_at(db_url, tmp_path):
    with clients_on(db_url, tmp_path) as make:  # the server's own rate limit: these tests are of it
        yield make


def test_a_researchers_script_on_the_servers_machine_is_not_rate_limited(client_at):
    local = client_at(LOCAL, plan_rate_limit="1/minute")
    # an empty body is refused by validation (422) after the limit's check: what counts is "not 429"
    assert [local.post("/control", json={}).status_code for _ in range(5)] == [422] * 5
    ipv6 = client_at(("::1", 40000), plan_rate_limit="1/minute")
    assert [ipv6.post("/control", json={}).status_code for _ in range(3)] == [422] * 3


def test_a_script_that_reaches_the_server_through_the_machines_own_lan_address_is_not_rate_limited(client_at):
    # `hopper serve --host 192.0.2.9` and a script on that machine dialing 192.0.2.9: it sends from 192.0.2.9
    lan = {"base_url": "http://192.0.2.9:8000", "allowed_hosts": ["192.0.2.9"], "plan_rate_limit": "1/minute",
           "api_token": TOKEN}
    same = client_at(("192.0.2.9", 40000), **lan)
    assert [same.post("/control", json={}).status_code for _ in range(4)] == [422] * 4
    stranger = client_at(("192.0.2.10", 40000), **lan)  # a neighbour on the LAN is a stranger
    assert [stranger.post("/control", json={}).status_code for _ in range(2)] == [422, 429]


def test_the_machines_own_addresses_are_its_and_count_as_local(client_at):
    ours = machine_addresses()
    for ip in ours:  # truth: only an address of this machine can be bound
        with socket.socket(socket.AF_INET6 if ip.version == 6 else socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind((str(ip), 0))
    named = {i[4][0] for i in socket.getaddrinfo(socket.gethostname(), None)}
    assert {str(ip) for ip in ours} >= {a for a in named if not ipaddress.ip_address(a).is_loopback}
    assert is_this_machine({}, "127.0.0.1") and is_this_machine({}, "::1") and not is_this_machine({}, "203.0.113.5")
    assert not is_this_machine({}, "testclient") and not is_this_machine({}, None)
    for ip in ours:  # (on a machine with a LAN address) a client from it is not limited
        c = client_at((str(ip), 40000), plan_rate_limit="1/minute", api_token=TOKEN)
        assert [c.post("/control", json={}).status_code for _ in range(3)] == [422] * 3, ip


def test_an_anonymous_client_on_another_machine_is_rate_limited_and_told_how_not_to_be(client_at):
    remote = client_at(REMOTE, plan_rate_limit="1/minute", api_token=TOKEN)
    assert remote.post("/control", json={}).status_code == 422
    r = remote.post("/control", json={})
    assert r.status_code == 429 and "203.0.113.5" in r.json()["detail"]
    assert "other machines" in r.json()["detail"] and "token" in r.json()["detail"]
    assert "server's machine: loopback, or one of its own addresses" in r.json()["detail"]  # what is exempt
    assert remote.post("/control", json={}, headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 422


def test_a_strangers_plan_is_cut_to_the_anonymous_ceiling_and_no_one_elses_is():
    s = Settings(database_url="sqlite://", anonymous_max_nodes=2000, anonymous_time_budget_ms=1500)
    big = plan_request(start=[2.0, 1.3], goal=[5.0, 1.3], max_nodes=10_000, time_budget_ms=10_000)
    cut = anonymous_ceiling(big, s)
    assert (cut.max_nodes, cut.time_budget_ms) == (2000, 1500)
    default = anonymous_ceiling(plan_request(start=[2.0, 1.3], goal=[5.0, 1.3]), s)  # the 2000 ms default budget
    assert (default.max_nodes, default.time_budget_ms) == (1000, 1500)
    small = plan_request(start=[2.0, 1.3], goal=[5.0, 1.3], max_nodes=50, time_budget_ms=100)
    assert anonymous_ceiling(small, s) is small


def test_the_ceiling_reaches_the_stored_plan_of_a_stranger_and_not_the_token_holders(client_at, tmp_path):
    from tests.helpers import store_paper_table
    from tests.service.api.conftest import PLAN_CONFIG
    from workers.train import train_policy

    remote = client_at(REMOTE, api_token=TOKEN, plan_rate_limit=None)
    store = remote.app.state.context.store
    store_paper_table(store)
    train_policy(store, config=PLAN_CONFIG, checkpoint_dir=tmp_path / "ck")
    ask = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "max_nodes": 10_000, "time_budget_ms": 5000}
    anonymous = remote.post("/plan", json=ask)
    held = remote.post("/plan", json=ask, headers={"Authorization": f"Bearer {TOKEN}"})
    assert anonymous.status_code == held.status_code == 200
    stored = {r.json()["id"]: remote.get(f"/plans/{r.json()['id']}").json()["request"] for r in (anonymous, held)}
    assert stored[anonymous.json()["id"]]["max_nodes"] == 2000
    assert stored[anonymous.json()["id"]]["time_budget_ms"] == 2000
    assert stored[held.json()["id"]]["max_nodes"] == 10_000 and stored[held.json()["id"]]["time_budget_ms"] == 5000


def _request(app, address, token: str | None = None) -> Request:
    headers = [(b"authorization", f"Bearer {token}".encode())] if token else []
    return Request({"type": "http", "method": "POST", "path": "/plan", "headers": headers, "client": address,
                    "app": app, "query_string": b""})


def within(seconds: float, work, priority: bool = False) -> Turn:
    """A turn that waits at most `seconds` for its slot."""
    return Turn(work, until=time.perf_counter() + seconds, priority=priority)


def test_anonymous_load_leaves_a_slot_to_the_token_and_to_control():
    """Three strangers' plans that hold their slot until released: one runs, two wait; meanwhile a token
    holder's plan and a /control call (priority) are each served at once. Before, two strangers held
    both slots, and the token holder waited until its wait ran out (503)."""
    assert [anonymous_slots(n) for n in (1, 2, 3, 8)] == [1, 1, 2, 7]

    async def main():
        app = SimpleNamespace(state=SimpleNamespace(
            settings=Settings(database_url="sqlite://", api_token=TOKEN), context=SimpleNamespace(gate=ComputeGate(2))))
        release, running = threading.Event(), []

        def hold():
            running.append(1)
            release.wait(60)
            return "stranger"

        strangers = [asyncio.create_task(in_turn(_request(app, REMOTE), hold)) for _ in range(3)]
        try:
            for _ in range(1000):
                if running:
                    break
                await asyncio.sleep(0.01)
            token = await in_turn(_request(app, REMOTE, TOKEN), within(20, lambda: "token"))
            control = await in_turn(_request(app, REMOTE), within(20, lambda: "control", priority=True))
            local = await in_turn(_request(app, LOCAL), within(20, lambda: "local"))
            held_at_once = len(running)
            with pytest.raises(Unavailable):  # a fourth stranger waits behind the share, not beside it
                await in_turn(_request(app, REMOTE), within(0.2, lambda: "never"))
        finally:
            release.set()
        return token, control, local, held_at_once, await asyncio.gather(*strangers)

    token, control, local, held_at_once, strangers = asyncio.run(main())
    assert (token, control, local) == ("token", "control", "local")
    assert held_at_once == 1 and strangers == ["stranger"] * 3


def test_every_route_that_computes_is_in_a_bucket_of_its_own(client_at):
    for k, path in enumerate(("/plans/1/figure.png", "/executions/1/figure.png", "/executions/1/animation.gif",
                              "/policies/1/funnels.png")):  # the figures share one bucket: a client address each
        c = client_at((f"203.0.113.{100 + k}", 40000), plan_rate_limit="1/minute", api_token=TOKEN)
        first, second = c.get(path), c.get(path)
        assert first.status_code != 429 and second.status_code == 429, (path, first.status_code, second.status_code)
    remote = client_at(REMOTE, plan_rate_limit="1/minute", api_token=TOKEN)
    assert remote.get("/plans/1/figure.png").status_code == 404
    for path in ("/stats", "/samples.csv"):
        first, second = remote.get(path), remote.get(path)
        assert first.status_code != 429 and second.status_code == 429, (path, first.status_code, second.status_code)
    assert remote.get("/jobs/1/samples.csv").status_code == 429  # the exports' one bucket
    # each bucket counts apart: /plan still has its one request (the empty body is 422: it was not limited)
    assert remote.post("/plan", json={}).status_code == 422
    for path, body in (("/plans/1/executions", {}), ("/benchmarks", {})):
        auth = {"Authorization": f"Bearer {TOKEN}"}
        assert remote.post(path, json=body, headers=auth).status_code != 429  # the token is not counted


def test_stats_is_closed_when_reads_need_the_token(client_at):
    closed = client_at(LOCAL, api_token=TOKEN, api_token_reads=True)
    assert closed.get("/stats").status_code == 401
    assert closed.get("/stats", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200


def test_token_guesses_are_throttled_per_address_and_a_locked_out_guesser_learns_nothing(client_at):
    remote = client_at(REMOTE, api_token=TOKEN, failed_auth_limit="5/minute", plan_rate_limit=None)
    wrong = [remote.post("/jobs/1/cancel", headers={"Authorization": f"Bearer guess{i}"}).status_code
             for i in range(6)]
    assert wrong == [401] * 5 + [429]
    right = remote.post("/jobs/1/cancel", headers={"Authorization": f"Bearer {TOKEN}"})
    assert right.status_code == 429  # the right token too, from this address, until the window moves on
    logins = [remote.post("/ui/session", json={"token": TOKEN}).status_code for _ in range(2)]
    assert logins == [429, 429]
    other = client_at(("203.0.113.99", 1), api_token=TOKEN, failed_auth_limit="5/minute")
    assert [other.post("/ui/session", json={"token": f"g{i}"}).status_code for i in range(6)] == [401] * 5 + [429]
    assert other.post("/jobs/1/cancel", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 429


def test_a_wrong_token_on_a_read_or_a_plan_is_refused_and_counted_not_served_as_anonymous(client_at):
    # reads and plans are open (no HOPPER_API_TOKEN_READS): no token is served as a stranger, a wrong one is told
    remote = client_at(REMOTE, api_token=TOKEN, failed_auth_limit="5/minute", plan_rate_limit=None)
    plan = {"start": [2, 1.3], "goal": [5, 1.3], "seed": 1}
    assert remote.get("/jobs").status_code == 200  # no token: an anonymous read
    r = remote.post("/plan", json=plan, headers={"Authorization": "Bearer wrong0"})
    assert r.status_code == 401 and "not this server's" in r.json()["detail"] and "WWW-Authenticate" in r.headers
    codes = [remote.get("/jobs", headers={"Authorization": f"Bearer wrong{i}"}).status_code for i in range(1, 5)]
    assert codes == [401] * 4
    # five wrong tokens from this address: the right one is 429 too until the window moves on
    assert remote.get("/jobs", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 429
    other = client_at(("203.0.113.77", 1), api_token=TOKEN, failed_auth_limit="5/minute")
    assert other.get("/jobs", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
    # a write with a wrong token is counted once, not by the read check as well
    third = client_at(("203.0.113.78", 1), api_token=TOKEN, failed_auth_limit="2/minute")
    assert third.post("/jobs/1/cancel", headers={"Authorization": "Bearer g1"}).status_code == 401
    assert third.post("/jobs/1/cancel", headers={"Authorization": "Bearer g2"}).status_code == 401


def test_the_documentation_pages_send_a_csp_that_allows_only_their_own_script_and_no_framing(client_at):
    import base64
    import hashlib
    import re

    c = client_at(LOCAL)
    for path in ("/docs", "/redoc"):
        r = c.get(path)
        csp = r.headers["content-security-policy"]
        assert "frame-ancestors 'none'" in csp and r.headers["x-frame-options"] == "DENY", path
        assert "'unsafe-inline'" not in csp.split("script-src", 1)[1].split(";", 1)[0], path
        for script in re.findall(r"<script>(.*?)</script>", r.text, flags=re.S):  # each inline one, by its hash
            digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
            assert f"'sha256-{digest}'" in csp, path
    assert "sha256-" in c.get("/docs").headers["content-security-policy"]  # Swagger UI has its inline start-up
