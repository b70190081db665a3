"""Caps on what is held at once: the requests one client address may hold (from its first header to
its answer's last byte), and the requests being served (from their body in to their answer's start)."""

from __future__ import annotations

import time

from service.api.access import is_loopback_address, token_matches
from service.api.errors import send_error
from service.settings import Settings


class ClientLimit:
    """The outermost guard after the Host check. It stamps the request's arrival (time budgets and the
    body's deadline count from here) and caps the requests one client address may hold at once, from
    their first header to their answer's last byte (a stalled body, a reader that never reads):
    beyond HOPPER_MAX_PER_CLIENT, 503 at once. Clients on this machine and the token's holders are not
    capped: the cap keeps one remote address from holding the service, not its owner."""

    def __init__(self, app, settings: Settings):
        self.app = app
        self.settings = settings
        self.held: dict[str, int] = {}  # per client address; the event loop is one thread: no lock needed

    def _exempt(self, scope, host: str | None) -> bool:
        if is_loopback_address(host):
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
        host = scope["client"][0] if scope.get("client") else None
        cap = self.settings.max_per_client
        if scope.get("path") == "/health" or self._exempt(scope, host):
            return await self.app(scope, receive, send)
        if self.held.get(host, 0) >= cap:
            return await send_error(send, 503, f"too many requests at once from {host} (the limit is {cap} per "
                                                "client address, HOPPER_MAX_PER_CLIENT); retry", [(b"retry-after", b"1")])
        self.held[host] = self.held.get(host, 0) + 1
        try:
            await self.app(scope, receive, send)
        finally:
            self.held[host] -= 1
            if not self.held[host]:
                del self.held[host]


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
            return await send_error(send, 503, f"too many requests in flight (the limit is {self.limit}); retry",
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
