"""Guards in front of every route: who may change state, how deep a body may nest, how much is
served at once, how many plans an anonymous client may ask for, what a path id may be. Each
answers with the API's one error shape, {"detail": ...}."""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import json
import math
import re
import secrets
import time
from typing import Annotated

import anyio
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


def _session_mac(settings: Settings, issued: int, sid: str) -> str:
    key = _derived(settings, b"hopper-ui-session").encode()
    return hmac.new(key, f"{issued}.{sid}".encode(), hashlib.sha256).hexdigest()


def session_value(settings: Settings, issued: float | None = None) -> str | None:
    """A new session's cookie: `issued.id.mac`, a random id signed with its issue time (HMAC with a key
    derived from the token), so that it is worthless after HOPPER_SESSION_MAX_AGE_SECONDS whatever the
    browser keeps, and no two log-ins share a value. None when no token is set."""
    if settings.api_token is None:
        return None
    issued = int(time.time() if issued is None else issued)
    sid = secrets.token_urlsafe(16)
    return f"{issued}.{sid}.{_session_mac(settings, issued, sid)}"


#: Clock skew between worker processes (or machines) a session's issue time may show.
SESSION_SKEW_SECONDS = 60


def signed_session(settings: Settings, value: str | None, now: float | None = None) -> tuple[str, int] | None:
    """(id, expiry in Unix seconds) of `value` when it is a session cookie this server signed, issued at
    most HOPPER_SESSION_MAX_AGE_SECONDS ago (and not in the future, beyond the skew allowed); else None.
    Whether it was logged out is the store's to say (session_revoked)."""
    if settings.api_token is None or not value:
        return None
    issued, _, rest = value.partition(".")
    sid, _, mac = rest.partition(".")
    if not issued.isdigit() or len(issued) > 12 or not sid or not mac:
        return None
    if not secrets.compare_digest(mac.encode(), _session_mac(settings, int(issued), sid).encode()):
        return None
    age = (time.time() if now is None else now) - int(issued)
    if not -SESSION_SKEW_SECONDS <= age <= settings.session_max_age_seconds:
        return None
    return sid, int(issued) + settings.session_max_age_seconds


def session_valid(settings: Settings, value: str, now: float | None = None) -> bool:
    """`value` is a session cookie this server signed, within its maximum age (revocation aside)."""
    return signed_session(settings, value, now) is not None


def _session_live(request: Request) -> bool:
    """The request's cookie is a signed session within its age that was not logged out (reads the store)."""
    signed = signed_session(request.app.state.settings, request.cookies.get(SESSION_COOKIE))
    return signed is not None and not request.app.state.context.store.revoked_sessions.is_revoked(signed[0])


async def load_session(request: Request) -> None:
    """Every route's first dependency: whether the request's session is live, decided once per request
    and kept in request.state for has_session; the store is read in a worker thread (the event loop never
    waits for it), and only for a cookie whose signature holds."""
    settings = request.app.state.settings
    if signed_session(settings, request.cookies.get(SESSION_COOKIE)) is None:
        request.state.session = False
    else:
        request.state.session = await anyio.to_thread.run_sync(lambda: _session_live(request))


async def revoke_session(request: Request) -> None:
    """Log-out: the request's session id is refused by every worker process until it would have expired."""
    signed = signed_session(request.app.state.settings, request.cookies.get(SESSION_COOKIE))
    if signed is not None:
        sid, expires_at = signed
        store = request.app.state.context.store
        await anyio.to_thread.run_sync(lambda: store.revoked_sessions.revoke(sid, expires_at=expires_at))
    request.state.session = False


def csrf_token(settings: Settings) -> str | None:
    return _derived(settings, b"hopper-ui-csrf")


def has_session(request: Request) -> bool:
    """The request carries a live dashboard session cookie (False when no token is set): as load_session
    found it, or (outside a route) read now."""
    known = getattr(request.state, "session", None)
    return known if known is not None else _session_live(request)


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


async def _check(request: Request, credentials: HTTPAuthorizationCredentials | None, *, changes_state: bool) -> None:
    settings: Settings = request.app.state.settings
    if credentials is not None and settings.api_token is not None:  # a guess is counted (HOPPER_FAILED_AUTH_LIMIT)
        await request.app.state.plan_rate_limit.token_checked(request, _has_token(settings, credentials))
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
    await _check(request, credentials, changes_state=True)


async def require_read(request: Request,
                       credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """Reads and plans need it only when HOPPER_API_TOKEN_READS=true. A token sent where none is needed
    is checked all the same: a wrong one is 401 and counted (HOPPER_FAILED_AUTH_LIMIT), not served as an
    anonymous client's request without a word (its plans cut to the stranger's ceiling, its guesses free)."""
    settings: Settings = request.app.state.settings
    if settings.api_token_reads:
        await _check(request, credentials, changes_state=False)
    elif credentials is not None and settings.api_token is not None and not _changes_state(request):
        matched = _has_token(settings, credentials)
        await request.app.state.plan_rate_limit.token_checked(request, matched)
        if not matched:
            raise HTTPException(status_code=401, headers={"WWW-Authenticate": 'Bearer realm="hopper-rrt"'},
                                detail="the bearer token sent is not this server's (HOPPER_API_TOKEN): send the "
                                       "right one, or none to be served as an anonymous client")


def _changes_state(request: Request) -> bool:
    """The route is a write (require_write checks its token, and counts it once)."""
    route = request.scope.get("route")
    return bool((getattr(route, "openapi_extra", None) or {}).get(CHANGES_STATE))


def bearer_of(request: Request) -> HTTPAuthorizationCredentials | None:
    """The request's Authorization header as the bearer scheme reads it (for code outside a dependency)."""
    scheme, _, token = request.headers.get("authorization", "").partition(" ")
    return HTTPAuthorizationCredentials(scheme=scheme, credentials=token.strip()) if token else None


def authenticated(request: Request, credentials: HTTPAuthorizationCredentials | None) -> bool:
    """The request carries the server's token, or the dashboard's session (False when none is set:
    every client is anonymous)."""
    return _has_token(request.app.state.settings, credentials) or has_session(request)


def is_stranger(request: Request) -> bool:
    """An anonymous client on another machine of a server that tells clients apart (it has a token, or
    was told to serve anonymous clients): its plans get the smaller ceiling and the anonymous share
    of the computing slots. A server without either is reached from this machine only."""
    settings: Settings = request.app.state.settings
    if settings.api_token is None and not settings.allow_anonymous:
        return False
    client = request.client.host if request.client else None
    return not is_loopback_address(client) and not authenticated(request, bearer_of(request))


class PlanRateLimit:
    """At most HOPPER_PLAN_RATE_LIMIT requests of each computing kind (a bucket: plans, /control,
    figures, executions, exports, /stats, logins) per client address without the token; beyond it 429
    with Retry-After. The counts are kept in the store (db/repositories/rate_counts.py: a sliding window
    over fixed windows, one atomic increment a request), so every worker process of `hopper serve
    --workers N` counts against the same limit (counted per process, 2 workers let 6 plans through a
    3-per-minute limit). A request with the token is not counted, nor one from this machine (loopback: a
    researcher's script against their own `hopper serve`); what is limited is an anonymous client on
    another machine (HOPPER_ALLOW_ANONYMOUS=true, or reads open on a served address). Failed token
    checks (a bearer header or a login that does not match) are counted apart, from every address:
    HOPPER_FAILED_AUTH_LIMIT."""

    def __init__(self, rate: str | None, failed_auth: str | None = None):
        from limits import parse

        self.rate = parse(rate) if rate else None
        self.failed_auth = parse(failed_auth) if failed_auth else None

    @staticmethod
    async def _count(request: Request, rate, bucket: str, client: str, *, only_look: bool = False):
        """The store's verdict on one more request (counted unless only_look), from a worker thread: the
        event loop never waits for the database."""
        counts = request.app.state.context.store.rate_counts
        call = counts.peek if only_look else counts.hit
        return await anyio.to_thread.run_sync(
            lambda: call(bucket, client, amount=rate.amount, period=rate.get_expiry()))

    @staticmethod
    def _refuse(verdict, detail: str) -> None:
        raise HTTPException(status_code=429, headers={"Retry-After": str(max(1, math.ceil(verdict.retry_after)))},
                            detail=detail)

    async def __call__(self, request: Request, credentials: HTTPAuthorizationCredentials | None,
                       bucket: str = "plan") -> None:
        client = request.client.host if request.client else "unknown"
        if self.rate is None or is_loopback_address(client) or authenticated(request, credentials):
            return
        verdict = await self._count(request, self.rate, bucket, client)
        if not verdict.allowed and bucket == "login":  # the token is what a log-in sends: no advice to send it
            self._refuse(verdict, f"more than {self.rate} log-in attempts from {client}; retry later "
                                  "(HOPPER_PLAN_RATE_LIMIT: or use the bearer token, which is not limited)")
        if not verdict.allowed:
            self._refuse(verdict, f"more than {self.rate} {bucket} requests from {client} without the token; retry "
                                  "later (HOPPER_PLAN_RATE_LIMIT limits anonymous clients on other machines: send the "
                                  "bearer token, or run the client on the server's machine)")

    async def token_checked(self, request: Request, matched: bool) -> None:
        """A token was checked: a wrong one is counted, and once an address sent HOPPER_FAILED_AUTH_LIMIT
        of them every check from it is 429 until the window moves on, the right token's too (else a
        guesser would tell the right one by its answer, and guess on at full speed)."""
        if self.failed_auth is None:
            return
        client = request.client.host if request.client else "unknown"
        verdict = await self._count(request, self.failed_auth, "failed-auth", client, only_look=True)
        if not verdict.allowed:
            self._refuse(verdict, f"more than {self.failed_auth} wrong tokens from {client}; retry later")
        if not matched:
            await self._count(request, self.failed_auth, "failed-auth", client)


def rate_limited(bucket: str):
    """The dependency that counts a request in `bucket` (see PlanRateLimit)."""
    async def limit(request: Request,
                    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
        await request.app.state.plan_rate_limit(request, credentials, bucket)

    return Depends(limit)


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
PlanRateLimited = rate_limited("plan")

#: What a route that changes state declares: the token check, and a mark in its OpenAPI operation.
CHANGES_STATE = "x-changes-state"
WRITE_ROUTE = {"dependencies": [WriteAccess], "openapi_extra": {CHANGES_STATE: True}}


def computing_write_route(bucket: str) -> dict:
    """WRITE_ROUTE for a route that computes in the request: its requests counted in `bucket` too."""
    return {**WRITE_ROUTE, "dependencies": [WriteAccess, rate_limited(bucket)]}


async def _send_error(send, status: int, detail: str, headers: list | None = None) -> None:
    await _send_json(send, status, {"detail": detail}, headers)


async def _send_json(send, status: int, content: dict, headers: list | None = None) -> None:
    body = json.dumps(content).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *(headers or [])]})
    await send({"type": "http.response.body", "body": body})


#: The bytes of JSON's nesting, and the strings (inside which a bracket is text). Possessive runs
#: (`*+`, no backtracking) and an unterminated string running to the end keep this one linear pass:
#: `"(?:[^"\\]|\\.)*"` restarted a scan to the end at every quote of an unterminated string of
#: escaped quotes (64 KiB held the event loop 18.9 s, quadrupling as the body doubled).
_JSON_STRING = re.compile(rb'(?s)"[^"\\]*+(?:\\.?[^"\\]*+)*+(?:"|\Z)')
_BRACKETS = re.compile(rb"[\[\]{}]")


def json_depth(body: bytes) -> int:
    """How deep a JSON text nests (0 for a scalar), counted over its bytes: no parser recursion."""
    brackets = np.frombuffer(b"".join(_BRACKETS.findall(_JSON_STRING.sub(b"", body))), dtype=np.uint8)
    if not len(brackets):
        return 0
    opens = (brackets == ord("[")) | (brackets == ord("{"))
    return int(np.cumsum(np.where(opens, 1, -1)).max())


class BodyTooSlow(Exception):
    """The body did not arrive by its deadline."""


async def _take_body(receive, limit: int | None = None, deadline: float | None = None) -> tuple[list, bytes] | None:
    """A request's body messages and bytes, read to their end; None once they pass `limit` bytes.
    BodyTooSlow when the whole body is not in by `deadline` (time.monotonic()): a client that sends
    headers and a few bytes, then nothing, would else hold its request open without end."""
    messages, body = [], bytearray()
    while True:
        left = float("inf") if deadline is None else deadline - time.monotonic()
        with anyio.move_on_after(left) as wait:
            message = await receive()
        if wait.cancelled_caught:
            raise BodyTooSlow
        messages.append(message)
        if message["type"] != "http.request":
            break
        body += message.get("body", b"")
        if limit is not None and len(body) > limit:
            return None
        if not message.get("more_body", False):
            break
    return messages, bytes(body)


def body_deadline(scope) -> float | None:
    """When the request's body must be in (set by ClientLimit, the outermost guard, as the request arrives)."""
    return scope.get("state", {}).get("body_deadline")


async def _send_too_slow(send, seconds: float) -> None:
    await _send_error(send, 408, f"the request body did not arrive within {seconds:g} s "
                                 "(HOPPER_BODY_TIMEOUT_SECONDS)", [(b"connection", b"close")])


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
        try:
            taken = await _take_body(receive, self.limit, body_deadline(scope))
        except BodyTooSlow:
            return await _send_too_slow(send, scope["state"]["body_timeout"])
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
        try:  # at most max_body_bytes: BodyLimit, around this, counts
            messages, body = await _take_body(receive, deadline=body_deadline(scope))
        except BodyTooSlow:
            return await _send_too_slow(send, scope["state"]["body_timeout"])
        if json_depth(body) > self.limit:
            detail = [{"type": "json_too_deep", "loc": ["body"], "input": None,
                       "msg": f"the JSON body nests deeper than {self.limit} levels"}]
            return await _send_json(send, 422, {"detail": detail})
        await self.app(scope, _replaying(messages, receive), send)


def is_loopback_address(host: str | None) -> bool:
    """A client on this machine (127.0.0.0/8, ::1): a researcher's own script, not a stranger."""
    if host is None:
        return False
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # "testclient", a unix socket's path: not known to be this machine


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
            return await _send_error(send, 503, f"too many requests at once from {host} (the limit is {cap} per "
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
            return await _send_error(send, 503, f"too many requests in flight (the limit is {self.limit}); retry",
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
