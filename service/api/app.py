"""The FastAPI application factory: routes that parse, call a use case and render."""

from __future__ import annotations

import math
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from db.errors import StoreError
from service.api.deps import reject_unknown_query
from service.api.limits import CHANGES_STATE, BodyLimit, InFlightLimit, ReadAccess
from service.api.routes import executions, health, jobs, plans, policies, table
from service import __version__
from service.settings import Settings
from service.usecases.context import open_context
from service.usecases.errors import UseCaseError, translate
from workers.policy import CheckpointError


def _clean(v):
    """JSON has no NaN or infinity: echo such inputs as text."""
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    return v


def allowed_methods(app: FastAPI, scope) -> list[str]:
    """The methods some route fully matches for this request's path."""
    from starlette.routing import Match

    out = []
    for method in ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE"):
        probe = {**scope, "method": method}
        if any(route.matches(probe)[0] == Match.FULL for route in app.router.routes):
            out.append(method)
    return out


def warm_up() -> None:
    """Load (or, on a fresh checkout, compile) the model's kernels before serving: else the first
    job request (its limit cycles are checked) or plan would wait seconds for numba."""
    from workers.model import apex_map, make_propagator

    apex_map([3.0, 1.5], [0.227, 0.0, 0.0])
    make_propagator("fast").propagate((3.0, 1.5), (0.227, 0.0, 0.0))


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # The database is migrated before the app serves (alembic upgrade head).
        app.state.context = ctx = open_context(settings, migrate=True)
        warm_up()
        app.state.runner = None
        if settings.run_jobs:
            from service.usecases.jobrunner import JobRunner

            app.state.runner = JobRunner(ctx.store, settings)
            app.state.runner.start()
        yield
        if app.state.runner is not None:
            app.state.runner.shutdown()
        ctx.close()

    # operationId = the route function's name (make_plan, list_jobs, ...): stable, and what a client
    # generated from the document calls its functions (FastAPI's default appends the path and method).
    app = FastAPI(title="hopper-rrt", version=__version__, lifespan=lifespan, dependencies=[Depends(reject_unknown_query)],
                  generate_unique_id_function=lambda route: route.name,
                  description="Feedback motion planning of a spring-mass hopper by composing orbital Lyapunov "
                              "functions with RRT (Zamani, Galloway, Bhounsule, ICRA 2019): plan requests, "
                              "optimisation and training jobs, and the optimisation table.")
    app.state.settings = settings
    app.include_router(health.router)
    for r in (plans.router, executions.router, jobs.router, table.router, policies.router):
        app.include_router(r, dependencies=[ReadAccess])
    # Outermost first: refuse a burst before reading any body, then cap the body.
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    app.add_middleware(InFlightLimit, limit=settings.max_in_flight)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, exc: RequestValidationError):
        errors = [{k: _clean(v) for k, v in e.items() if k not in ("ctx", "url")} for e in exc.errors()]
        return JSONResponse(status_code=422, content={"detail": jsonable_encoder(errors)})

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException):
        headers = dict(exc.headers or {})
        if exc.status_code == 405:
            # Starlette names only the first route whose path matched; list every method of the path.
            headers["Allow"] = ", ".join(allowed_methods(app, request.scope))
        return JSONResponse(status_code=exc.status_code, content={"detail": exc.detail}, headers=headers)

    @app.exception_handler(UseCaseError)
    async def _use_case_error(_request: Request, exc: UseCaseError):
        return JSONResponse(status_code=exc.http_status, content={"detail": str(exc)})

    def openapi() -> dict:
        """FastAPI's document, with the bearer requirement as the server enforces it: optional (an empty
        alternative) where no token is configured, and for reads and plans unless HOPPER_API_TOKEN_READS."""
        if app.openapi_schema is None:
            from fastapi.openapi.utils import get_openapi

            doc = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
            for item in doc.get("paths", {}).values():
                for op in item.values():
                    if "security" not in op:
                        continue
                    required = settings.api_token is not None and (op.get(CHANGES_STATE) or settings.api_token_reads)
                    if not required:
                        op["security"] = [{}, *op["security"]]
            app.openapi_schema = doc
        return app.openapi_schema

    app.openapi = openapi

    async def _lower_layer_error(_request: Request, exc: Exception):
        known = translate(exc)  # the store down, a refused checkpoint: their use-case kinds
        return JSONResponse(status_code=known.http_status, content={"detail": str(known)})

    for cls in (StoreError, CheckpointError):
        app.add_exception_handler(cls, _lower_layer_error)

    return app
