"""Typed dependencies of the routes (as in the FastAPI full-stack template)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request
from fastapi.exceptions import RequestValidationError
from pydantic import BaseModel

from service.usecases.context import Context


def get_context(request: Request) -> Context:
    return request.app.state.context


ContextDep = Annotated[Context, Depends(get_context)]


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


def reject_unknown_query(request: Request) -> None:
    """An unknown query parameter is a mistake the client should hear of: 422 naming it, on every route."""
    declared = _declared_query(request.scope.get("route"))
    if declared is None:
        return
    unknown = [k for k in request.query_params if k not in declared]
    if unknown:
        raise RequestValidationError([{"type": "extra_forbidden", "loc": ("query", k), "msg": "Extra inputs are not "
                                       "permitted", "input": request.query_params[k]} for k in unknown])
