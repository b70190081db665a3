"""Guards in front of every route: who may change state, how large a body may be, how much is
served at once. Each answers with the API's one error shape, {"detail": ...}."""

from __future__ import annotations

import json
import secrets
import time
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from service.settings import Settings

_bearer = HTTPBearer(auto_error=False, description="HOPPER_API_TOKEN, when the server has one set")


def _check(settings: Settings, credentials: HTTPAuthorizationCredentials | None) -> None:
    if settings.api_token is None:
        return
    expected = settings.api_token.get_secret_value().encode()
    given = (credentials.credentials if credentials else "").encode()
    # compare_digest takes the same time wherever the strings differ
    if not (credentials and credentials.scheme.lower() == "bearer" and secrets.compare_digest(given, expected)):
        raise HTTPException(status_code=401, detail="a valid bearer token is required (Authorization: Bearer <token>)",
                            headers={"WWW-Authenticate": 'Bearer realm="hopper-rrt"'})


def require_write(request: Request,
                  credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """Routes that change state (jobs, training, executions) need the token whenever one is set."""
    _check(request.app.state.settings, credentials)


def require_read(request: Request,
                 credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """Reads and plans need it only when HOPPER_API_TOKEN_READS=true."""
    settings: Settings = request.app.state.settings
    if settings.api_token_reads:
        _check(settings, credentials)


WriteAccess = Depends(require_write)
ReadAccess = Depends(require_read)

#: What a route that changes state declares: the token check, and a mark in its OpenAPI operation.
CHANGES_STATE = "x-changes-state"
WRITE_ROUTE = {"dependencies": [WriteAccess], "openapi_extra": {CHANGES_STATE: True}}


async def _send_error(send, status: int, detail: str, headers: list | None = None) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *(headers or [])]})
    await send({"type": "http.response.body", "body": body})


class BodyLimit:
    """413 for a request body over `limit` bytes: by its Content-Length at once, or, for a body
    without one (chunked), by reading it up to the limit before the route sees any of it."""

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
        messages, size = [], 0
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                break
            size += len(message.get("body", b""))
            if size > self.limit:
                return await _send_error(send, 413, detail)
            if not message.get("more_body", False):
                break

        async def replay():
            return messages.pop(0) if messages else await receive()

        await self.app(scope, replay, send)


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
        try:
            await self.app(scope, receive, send)
        finally:
            self.in_flight -= 1
