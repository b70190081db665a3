"""Every error the API answers has one shape, {"detail": ...}, and is documented per route."""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel


class ErrorBody(BaseModel):
    detail: Any


#: The longest input (its JSON's characters) a 422 of the request's validation echoes back: a longer one is left out
#: (the error's msg names what is wrong: 4,097 segments echoed all of them, 33 kB, to say there were too many).
MAX_ECHOED_INPUT = 200


def echoed(error: dict) -> dict:
    """A validation error as the API answers it: pydantic's, its `input` left out when longer than MAX_ECHOED_INPUT."""
    if "input" in error and len(json.dumps(error["input"], default=str)) > MAX_ECHOED_INPUT:
        return {k: v for k, v in error.items() if k != "input"}
    return error


_DESCRIPTIONS = {
    400: "the request cannot be parsed (a body that is not UTF-8 JSON, a malformed Content-Length), or its Host "
         "is not one of HOPPER_ALLOWED_HOSTS",
    401: "a bearer token is required (HOPPER_API_TOKEN is set)",
    404: "no such id",
    409: "the request does not fit the current state",
    413: "the request body is larger than HOPPER_MAX_BODY_BYTES",
    422: "the request is malformed; detail names the fields",
    429: "too many plans from this client without the token (HOPPER_PLAN_RATE_LIMIT); Retry-After says when",
    503: "not available now (no policy yet, the database down or busy, too many requests in flight or exports "
         "streaming); Retry-After says when to retry",
}


#: What any route can answer: an unparsable request, a missing token (for reads only when
#: HOPPER_API_TOKEN_READS is set), a body over the limit, too many requests in flight.
ALWAYS = (400, 401, 413, 503)


def responses(*codes: int, rules: str = "") -> dict[int, dict]:
    """OpenAPI entries for the error statuses a route can answer (besides ALWAYS); `rules`: what a
    request's parameters must satisfy together, which a schema per parameter cannot say (its 422)."""
    out = {c: {"model": ErrorBody, "description": _DESCRIPTIONS[c]} for c in sorted({*codes, *ALWAYS})}
    if rules:
        out[422] = {"model": ErrorBody, "description": f"{_DESCRIPTIONS[422]}; also when {rules}"}
    return out


def file_response(media_type: str) -> dict[int, dict]:
    """The OpenAPI entry of a 200 that is a file (a figure, an animation, a CSV): binary content, so a
    generated client returns its bytes."""
    return {200: {"content": {media_type: {"schema": {"type": "string", "format": "binary"}}}}}


async def send_error(send, status: int, detail: str, headers: list | None = None) -> None:
    """{"detail": detail} answered straight from a middleware (ASGI), before any route or handler."""
    await send_json(send, status, {"detail": detail}, headers)


async def send_json(send, status: int, content: dict, headers: list | None = None) -> None:
    body = json.dumps(content).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            *(headers or [])]})
    await send({"type": "http.response.body", "body": body})
