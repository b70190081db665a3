"""Guards in front of every route: who may change state, how deep a body may nest, how much is
served at once, how many plans an anonymous client may ask for, what a path id may be. Each
answers with the API's one error shape, {"detail": ...}."""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import re
import secrets
import time
from typing import Annotated

import numpy as np
from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.convertors import Convertor

from service.settings import Settings

_bearer = HTTPBearer(auto_error=False, description="HOPPER_API_TOKEN, when the server has one set")


def _has_token(settings: Settings, credentials: HTTPAuthorizationCredentials | None) -> bool:
    """The request carries the server's token (False when none is set)."""
    if credentials is None or credentials.scheme.lower() != "bearer":
        return False
    return token_matches(settings, credentials.credentials)


def token_matches(settings: Settings, token: str) -> bool:
    """`token` is the server's token (False when none is set); compare_digest takes the same time wherever
    the strings differ."""
    return settings.api_token is not None and secrets.compare_digest(token.encode(),
                                                                     settings.api_token.get_secret_value().encode())


# --------------------------------------------------------------------------- the pages' session
#: The dashboard's cookie: a browser cannot add a bearer header to a page it navigates to, so /ui/login
#: trades the token for this cookie (HttpOnly: no script reads it; SameSite=Strict: no other site sends it).
SESSION_COOKIE = "hopper_session"
#: The header a page's script sends with every change of state it makes with the cookie (CSRF defence:
#: another site's page can neither read the value from the page nor set this header without CORS).
CSRF_HEADER = "x-csrf-token"


def _derived(settings: Settings, purpose: bytes) -> str | None:
    """A value derived from the token (HMAC-SHA256): the same in every worker process, worthless without
    the token, and not the token itself (the cookie and the page never hold it)."""
    if settings.api_token is None:
        return None
    return hmac.new(settings.api_token.get_secret_value().encode(), purpose, hashlib.sha256).hexdigest()


def session_value(settings: Settings) -> str | None:
    return _derived(settings, b"hopper-ui-session")


def csrf_token(settings: Settings) -> str | None:
    return _derived(settings, b"hopper-ui-csrf")


def has_session(request: Request) -> bool:
    """The request carries the dashboard's session cookie (False when no token is set)."""
    want = session_value(request.app.state.settings)
    got = request.cookies.get(SESSION_COOKIE)
    return want is not None and got is not None and secrets.compare_digest(got.encode(), want.encode())


def same_site(request: Request) -> bool:
    """Not sent by another site's page: browsers say so in Sec-Fetch-Site, else the Origin names the host.
    A client that is not a browser sends neither (and is not a CSRF vector)."""
    site = request.headers.get("sec-fetch-site")
    if site is not None:
        return site in ("same-origin", "none")
    origin = request.headers.get("origin")
    if origin is None:
        return True
    from urllib.parse import urlsplit

    return urlsplit(origin).netloc == request.headers.get("host")


def _check(request: Request, credentials: HTTPAuthorizationCredentials | None, *, changes_state: bool) -> None:
    settings: Settings = request.app.state.settings
    if _has_token(settings, credentials):
        return
    if changes_state and not same_site(request):
        # a state change another site's page made a browser send (a form posted to /jobs/1/cancel, say)
        raise HTTPException(status_code=403, detail="cross-site request refused (CSRF): send it from this "
                                                    "server's pages or with the bearer token")
    if settings.api_token is None:
        return
    if has_session(request):
        want = csrf_token(settings)
        if not changes_state or secrets.compare_digest(request.headers.get(CSRF_HEADER, "").encode(), want.encode()):
            return
        raise HTTPException(status_code=403, detail=f"the page's CSRF token is missing or wrong ({CSRF_HEADER}); "
                                                    "reload the page")
    raise HTTPException(status_code=401, detail="a valid bearer token is required (Authorization: Bearer <token>)",
                        headers={"WWW-Authenticate": 'Bearer realm="hopper-rrt"'})


async def require_same_site(request: Request) -> None:
    """The pages' own session routes (log in, log out): no other site's page may call them."""
    if not same_site(request):
        raise HTTPException(status_code=403, detail="cross-site request refused (CSRF)")


async def require_write(request: Request,
                        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """Routes that change state (jobs, training, executions) need the token whenever one is set (or the
    dashboard's session cookie with its CSRF header); from another site's page they are refused always."""
    _check(request, credentials, changes_state=True)


async def require_read(request: Request,
                       credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """Reads and plans need it only when HOPPER_API_TOKEN_READS=true."""
    if request.app.state.settings.api_token_reads:
        _check(request, credentials, changes_state=False)


def authenticated(request: Request, credentials: HTTPAuthorizationCredentials | None) -> bool:
    """The request carries the server's token, or the dashboard's session (False when none is set:
    every client is anonymous)."""
    return _has_token(request.app.state.settings, credentials) or has_session(request)


class PlanRateLimit:
    """At most HOPPER_PLAN_RATE_LIMIT plans per client address without the token (a moving window,
    the `limits` library's); beyond it 429 with Retry-After. A request with the token is not counted."""

    def __init__(self, rate: str | None):
        from limits import parse, storage, strategies

        self.rate = parse(rate) if rate else None
        self.window = strategies.MovingWindowRateLimiter(storage.MemoryStorage())

    def __call__(self, request: Request, credentials: HTTPAuthorizationCredentials | None) -> None:
        if self.rate is None or authenticated(request, credentials):
            return
        client = request.client.host if request.client else "unknown"
        if not self.window.hit(self.rate, "plan", client):
            reset = self.window.get_window_stats(self.rate, "plan", client).reset_time
            raise HTTPException(status_code=429, headers={"Retry-After": str(max(1, math.ceil(reset - time.time())))},
                                detail=f"more than {self.rate} plans from {client} without the token; retry later")


async def plan_rate_limit(request: Request,
                          credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    request.app.state.plan_rate_limit(request, credentials)


class IdConvertor(Convertor):
    """A row id in a path: 1 to 10 digits (2^31 - 1 has 10), so a 5000-digit number never reaches
    int() (Python refuses more than 4300 digits: a 500 before); a longer one matches no route (404),
    and the Id annotation answers 422 for 10 digits beyond the store's integers."""

    regex = "[0-9]{1,10}"

    def convert(self, value: str) -> int:
        return int(value)

    def to_string(self, value: int) -> str:
        return str(int(value))


async def is_anonymous(request: Request,
                       credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> bool:
    return not authenticated(request, credentials)


Anonymous = Annotated[bool, Depends(is_anonymous)]
WriteAccess = Depends(require_write)
ReadAccess = Depends(require_read)
PlanRateLimited = Depends(plan_rate_limit)

#: What a route that changes state declares: the token check, and a mark in its OpenAPI operation.
CHANGES_STATE = "x-changes-state"
WRITE_ROUTE = {"dependencies": [WriteAccess], "openapi_extra": {CHANGES_STATE: True}}


async def _send_error(send, status: int, detail: str, headers: list | None = None) -> None:
    await _send_json(send, status, {"detail": detail}, headers)


async def _send_json(send, status: int, content: dict, headers: list | None = None) -> None:
    body = json.dumps(content).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *(headers or [])]})
    await send({"type": "http.response.body", "body": body})


#: The bytes of JSON's nesting, and the strings (inside which a bracket is text).
_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')
_BRACKETS = re.compile(rb"[\[\]{}]")


def json_depth(body: bytes) -> int:
    """How deep a JSON text nests (0 for a scalar), counted over its bytes: no parser recursion."""
    brackets = np.frombuffer(b"".join(_BRACKETS.findall(_JSON_STRING.sub(b"", body))), dtype=np.uint8)
    if not len(brackets):
        return 0
    opens = (brackets == ord("[")) | (brackets == ord("{"))
    return int(np.cumsum(np.where(opens, 1, -1)).max())


async def _take_body(receive, limit: int | None = None) -> tuple[list, bytes] | None:
    """A request's body messages and bytes, read to their end; None once they pass `limit` bytes."""
    messages, body = [], bytearray()
    while True:
        message = await receive()
        messages.append(message)
        if message["type"] != "http.request":
            break
        body += message.get("body", b"")
        if limit is not None and len(body) > limit:
            return None
        if not message.get("more_body", False):
            break
    return messages, bytes(body)


def _replaying(messages: list, receive):
    """A receive() that hands on the messages already read, then the rest."""
    async def replay():
        return messages.pop(0) if messages else await receive()

    return replay


class BodyLimit:
    """413 for a request body over `limit` bytes: by its Content-Length at once, or, for a body
    without one (chunked), by reading it up to the limit before the route sees any of it.

    (FastAPI 0.168's max_body_size counts the same bytes, but answers a declared oversize body with
    text/plain "Content Too Large" from inside Starlette, where no handler of the app can give it
    the API's {"detail": ...} shape; measured, so this one stays.)"""

    def __init__(self, app, limit: int):
        self.app = app
        self.limit = limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        detail = f"the request body is larger than {self.limit:,} bytes"
        length = next((v for k, v in scope.get("headers", []) if k == b"content-length"), None)
        if length is not None:
            try:
                too_large = int(length) > self.limit
            except ValueError:
                return await _send_error(send, 400, "malformed Content-Length header")
            if too_large:
                return await _send_error(send, 413, detail)
            return await self.app(scope, receive, send)
        if scope.get("method") in ("GET", "HEAD", "DELETE", "OPTIONS"):
            return await self.app(scope, receive, send)
        # No Content-Length: take in the body (at most limit bytes), then hand it on.
        taken = await _take_body(receive, self.limit)
        if taken is None:
            return await _send_error(send, 413, detail)
        await self.app(scope, _replaying(taken[0], receive), send)


class JsonDepthLimit:
    """422 for a JSON body nested deeper than `limit`, before anything parses it (a parser, a
    validator and an error handler each recurse per level: 900 levels gave a RecursionError and
    thousands of log lines). The body's size is already bounded (BodyLimit, around this) when this
    reads it."""

    def __init__(self, app, limit: int):
        self.app = app
        self.limit = limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope.get("method") not in ("POST", "PUT", "PATCH"):
            return await self.app(scope, receive, send)
        messages, body = await _take_body(receive)  # at most max_body_bytes: BodyLimit, around this, counts
        if json_depth(body) > self.limit:
            detail = [{"type": "json_too_deep", "loc": ["body"], "input": None,
                       "msg": f"the JSON body nests deeper than {self.limit} levels"}]
            return await _send_json(send, 422, {"detail": detail})
        await self.app(scope, _replaying(messages, receive), send)


class InFlightLimit:
    """503 (with Retry-After) once `limit` requests are being served: a burst is refused at once
    instead of queueing without bound. /health is always served (compose healthchecks use it)."""

    def __init__(self, app, limit: int):
        self.app = app
        self.limit = limit
        self.in_flight = 0  # the event loop is one thread: no lock needed

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope.get("path") == "/health":
            return await self.app(scope, receive, send)
        scope.setdefault("state", {})["received_at"] = time.perf_counter()  # time budgets count from here
        if self.in_flight >= self.limit:
            return await _send_error(send, 503, f"too many requests in flight (the limit is {self.limit}); retry",
                                     [(b"retry-after", b"1")])
        self.in_flight += 1
        received_at = scope["state"]["received_at"]

        async def timed(message):
            # Server-Timing: what the server spent on the request, from here to its answer's first byte
            # (a client can tell it from the network; bench/plan.py takes the planner's share out of it)
            if message["type"] == "http.response.start":
                dur = (time.perf_counter() - received_at) * 1000.0
                message = {**message, "headers": [*message.get("headers", []),
                                                  (b"server-timing", f"app;dur={dur:.3f}".encode())]}
            await send(message)

        try:
            await self.app(scope, receive, timed)
        finally:
            self.in_flight -= 1
