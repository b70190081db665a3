"""Typed dependencies of the routes (as in the FastAPI full-stack template)."""

from __future__ import annotations

import threading
from typing import Annotated, Callable, TypeVar

import anyio
from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel

from service.api.access import authenticated, bearer_of, is_stranger
from service.usecases.context import Context
from service.usecases.gate import ComputeGate, Turn

T = TypeVar("T")
V = TypeVar("V", bound=BaseModel)


# Dependencies are async where they never block: FastAPI runs a plain `def` dependency in a worker
# thread, and the hops cost a plan request about 3 ms of its 5 ms outside planning (measured).
async def get_context(request: Request) -> Context:
    return request.app.state.context


ContextDep = Annotated[Context, Depends(get_context)]


#: The fields of a job's provenance that a reader without the token sees when one is set: the host name,
#: kernel, Python version and commit tell a stranger which exploits would fit the server.
PUBLIC_PROVENANCE = ("version",)


def for_reader(request: Request, job: V) -> V:
    """The job (a JobView or JobReport) as this reader may see it: whole with the token, the session, or
    on a server without a token; else its provenance cut to PUBLIC_PROVENANCE and no runner (which is
    host/pid, the host name again)."""
    if request.app.state.settings.api_token is None or authenticated(request, bearer_of(request)):
        return job
    shown = {k: v for k, v in job.provenance.items() if k in PUBLIC_PROVENANCE} if job.provenance else job.provenance
    return job.model_copy(update={"provenance": shown, "runner": None})


def page_for_reader(request: Request, page: V) -> V:
    """A page of jobs, each as for_reader shows it."""
    return page.model_copy(update={"items": [for_reader(request, j) for j in page.items]})


#: How often a request that computes with a `stop` looks whether its client is still connected.
DISCONNECT_POLL_SECONDS = 0.25


async def _watch_client(request: Request, stop: threading.Event) -> None:
    """Set `stop` once the client has disconnected (uvicorn says so to a receive() after the body)."""
    while not stop.is_set():
        if await request.is_disconnected():
            stop.set()
            return
        await anyio.sleep(DISCONNECT_POLL_SECONDS)


async def in_turn(request: Request, turn: Turn[T] | Callable[[], T], *, stop: threading.Event | None = None) -> T:
    """The turn's work run through the context's compute gate (ComputeGate.run: it waits for a computing
    slot in the event loop, holding no thread; a stranger's request, access.is_stranger, first takes one of
    the anonymous share). A bare callable waits as long as it takes. When `stop` is given the client is
    watched meanwhile: once it has gone, `stop` is set for the work (a loop that checks it ends, and frees
    its slot) instead of computing an answer no one reads."""
    turn = turn if isinstance(turn, Turn) else Turn(turn)
    gate: ComputeGate = request.app.state.context.gate
    run = lambda: gate.run(turn, stranger=is_stranger(request))
    if stop is None:
        return await run()
    result, error = None, None
    async with anyio.create_task_group() as watching:
        watching.start_soon(_watch_client, request, stop)
        try:
            result = await run()
        except Exception as exc:  # raised past the group, not in it (where anyio would wrap it in a group)
            error = exc
        finally:
            watching.cancel_scope.cancel()
    if error is not None:
        raise error
    return result


def _declared_query(route) -> set[str] | None:
    """The query parameter names a route declares (the fields of a query model included)."""
    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return None
    names = set()
    for p in dependant.query_params:
        ann = getattr(p.field_info, "annotation", None)
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            names |= {f.alias or n for n, f in ann.model_fields.items()}
        else:
            names.add(p.alias or p.name)
    return names


async def reject_unknown_query(request: Request) -> None:  # async: it must not wait for a worker thread
    """An unknown query parameter is a mistake the client should hear of: 422 naming it, on every route."""
    declared = _declared_query(request.scope.get("route"))
    if declared is None:
        return
    unknown = [k for k in request.query_params if k not in declared]
    if unknown:
        raise RequestValidationError([{"type": "extra_forbidden", "loc": ("query", k), "msg": "Extra inputs are not "
                                       "permitted", "input": request.query_params[k]} for k in unknown])
