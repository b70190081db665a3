"""Guards on a request's body before any route reads it: its size (413), its nesting (422), and its
deadline (408 when a client sends headers and a few bytes, then nothing)."""

from __future__ import annotations

import re
import time

import anyio
import numpy as np

from service.api.errors import send_error, send_json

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
    await send_error(send, 408, f"the request body did not arrive within {seconds:g} s "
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
                return await send_error(send, 400, "malformed Content-Length header")
            if too_large:
                return await send_error(send, 413, detail)
            return await self.app(scope, receive, send)
        if scope.get("method") in ("GET", "HEAD", "DELETE", "OPTIONS"):
            return await self.app(scope, receive, send)
        # No Content-Length: take in the body (at most limit bytes), then hand it on.
        try:
            taken = await _take_body(receive, self.limit, body_deadline(scope))
        except BodyTooSlow:
            return await _send_too_slow(send, scope["state"]["body_timeout"])
        if taken is None:
            return await send_error(send, 413, detail)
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
            return await send_json(send, 422, {"detail": detail})
        await self.app(scope, _replaying(messages, receive), send)
