"""Caps on what is held at once: the requests one client address may hold (from its first header to
its answer's last byte), counted in the store for every worker process, and the requests being served
(from their body in to their answer's start), per process."""

from __future__ import annotations

import logging
import os
import secrets
import socket
import threading
import time

import anyio

from db.errors import StoreError
from service.api.access import is_this_machine, token_matches
from service.api.errors import send_error
from service.settings import Settings
from service.usecases.errors import translate

log = logging.getLogger("hopper.api")

#: How long a client's place is held without its process renewing it (a crashed worker's places are
#: free after this), and how often a process renews the places it holds.
HOLD_LEASE_SECONDS = 30.0
HOLD_RENEW_SECONDS = 10.0


class ClientHolds:
    """This process's places in the store's client_holds (db/repositories/client_holds.py): taken and
    given back per request from a worker thread (the event loop never waits for the database), their
    lease renewed by a thread of their own every HOLD_RENEW_SECONDS while the app runs. `store`: the app's
    context's store (service.api reaches the store through the context, never db.store)."""

    def __init__(self, store, *, lease: float = HOLD_LEASE_SECONDS, renew_every: float = HOLD_RENEW_SECONDS):
        self.store, self.lease, self.renew_every = store, lease, renew_every
        self.holder = f"{socket.gethostname()[:32]}/{os.getpid()}/{secrets.token_hex(4)}"
        self._stop = threading.Event()
        self._unreleased: list[tuple[str, int]] = []  # places a release could not give back (the database down)
        self._thread = threading.Thread(target=self._renew, name="client-holds", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        try:
            self.store.client_holds.release_all(self.holder)
        except StoreError:
            pass  # the database is down: the places expire with their lease

    def _renew(self) -> None:
        while not self._stop.wait(self.renew_every):
            try:
                while self._unreleased:  # given back first: else they would be renewed with the rest
                    client, slot = self._unreleased[0]
                    self.store.client_holds.release(client, slot, holder=self.holder)
                    self._unreleased.pop(0)
                self.store.client_holds.renew(self.holder, lease=self.lease)
            except StoreError:
                pass  # tried again at the next round; until the lease ends the places are held

    async def take(self, client: str, cap: int) -> int | None:
        return await anyio.to_thread.run_sync(
            lambda: self.store.client_holds.take(client, cap=cap, holder=self.holder, lease=self.lease))

    async def release(self, client: str, slot: int) -> None:
        with anyio.CancelScope(shield=True):  # given back even when the request was cancelled (a client gone)
            try:
                await anyio.to_thread.run_sync(
                    lambda: self.store.client_holds.release(client, slot, holder=self.holder))
            except StoreError:
                self._unreleased.append((client, slot))  # the renewing thread gives it back once it can


class ClientLimit:
    """The outermost guard after the Host check. It stamps the request's arrival (time budgets and the
    body's deadline count from here) and caps the requests one client address may hold at once, from
    their first header to their answer's last byte (a stalled body, a reader that never reads):
    beyond HOPPER_MAX_PER_CLIENT, 503 at once. The places are counted in the store (ClientHolds), so the
    cap holds for every worker process of `hopper serve --workers N` together (counted per process, it
    was N times the setting). Clients on this machine and the token's holders are not capped: the cap
    keeps one remote address from holding the service, not its owner."""

    def __init__(self, app, settings: Settings):
        self.app = app
        self.settings = settings

    def _exempt(self, scope, host: str | None) -> bool:
        if is_this_machine(scope, host):
            return True
        auth = next((v for k, v in scope.get("headers", []) if k == b"authorization"), b"").decode("latin-1")
        scheme, _, token = auth.partition(" ")
        return scheme.lower() == "bearer" and token_matches(self.settings, token.strip())

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        state = scope.setdefault("state", {})
        state["received_at"] = time.perf_counter()  # time budgets count from here
        state["body_timeout"] = self.settings.body_timeout_seconds
        state["body_deadline"] = time.monotonic() + self.settings.body_timeout_seconds
        host = scope["client"][0] if scope.get("client") else "unknown"
        cap = self.settings.max_per_client
        if scope.get("path") == "/health" or self._exempt(scope, host):
            return await self.app(scope, receive, send)
        holds: ClientHolds = scope["app"].state.client_holds
        try:
            slot = await holds.take(host, cap)
        except StoreError as exc:  # the database down or busy: the app's own answer to that (its handler is inside)
            err = translate(exc)
            if err.detail:
                log.warning("%s (%s)", err, err.detail)
            return await send_error(send, err.http_status, str(err), [(b"retry-after", b"1")])
        if slot is None:
            return await send_error(send, 503, f"too many requests at once from {host} (the limit is {cap} per "
                                                "client address for the whole service, HOPPER_MAX_PER_CLIENT); "
                                                "retry", [(b"retry-after", b"1")])
        try:
            await self.app(scope, receive, send)
        finally:
            await holds.release(host, slot)


class InFlightLimit:
    """503 (with Retry-After) once `limit` requests are being served: a burst is refused at once
    instead of queueing without bound. /health is always served (compose healthchecks use it).
    A request counts from when its body is in (the guards around this read it, with a deadline) to
    its answer's first message: 32 clients that send headers and no body, or that never read a
    large answer, hold no place here."""

    def __init__(self, app, limit: int):
        self.app = app
        self.limit = limit
        self.in_flight = 0  # the event loop is one thread: no lock needed

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope.get("path") == "/health":
            return await self.app(scope, receive, send)
        received_at = scope.setdefault("state", {}).setdefault("received_at", time.perf_counter())
        if self.in_flight >= self.limit:
            return await send_error(send, 503, f"too many requests in flight in this worker process (HOPPER_MAX_IN_FLIGHT: "
                                     f"{self.limit} per process); retry",
                                     [(b"retry-after", b"1")])
        self.in_flight += 1
        counted = True

        def leave():
            nonlocal counted
            if counted:
                counted = False
                self.in_flight -= 1

        async def timed(message):
            # Server-Timing: what the server spent on the request, from its arrival to its answer's first
            # byte (a client can tell it from the network; bench/plan.py takes the planner's share out of it)
            if message["type"] == "http.response.start":
                dur = (time.perf_counter() - received_at) * 1000.0
                message = {**message, "headers": [*message.get("headers", []),
                                                  (b"server-timing", f"app;dur={dur:.3f}".encode())]}
                leave()  # the answer is made; sending it to a slow reader holds no place in flight
            await send(message)

        try:
            await self.app(scope, receive, timed)
        finally:
            leave()
