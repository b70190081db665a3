"""The FastAPI application factory: routes that parse, call a use case and render."""

from __future__ import annotations

import logging
import math
from contextlib import asynccontextmanager
from pathlib import Path

import anyio

from fastapi import Depends, FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.middleware.trustedhost import TrustedHostMiddleware

from db.errors import StoreError
from service.api.deps import reject_unknown_query
from service.api.access import CHANGES_STATE, ReadAccess, machine_addresses
from service.api.body_limits import BodyLimit, JsonDepthLimit
from service.api.errors import echoed
from service.api.client_limits import ClientHolds, ClientLimit, InFlightLimit
from service.api.rate_limits import PlanRateLimit
from service.api.sessions import load_session
from service.api import pages
from service.api.routes import benchmarks, control, executions, health, jobs, plans, policies, robots, table, terrains
from service import __version__
from service.settings import Settings
from service.usecases.context import open_context
from service.usecases.errors import UseCaseError, translate
from workers.policy import CheckpointError

log = logging.getLogger("hopper.api")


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


def _error_response(exc: UseCaseError) -> JSONResponse:
    """The client's answer names what it may know; the operator's detail (the database's URL, the
    driver's line) goes to the log. A 503 says when to retry."""
    if exc.detail:
        log.warning("%s (%s)", exc, exc.detail)
    headers = {"Retry-After": "1"} if exc.http_status == 503 else None
    return JSONResponse(status_code=exc.http_status, content={"detail": str(exc)}, headers=headers)


STATIC = Path(__file__).parent / "static"


def _documentation(app: FastAPI) -> None:
    """/docs (Swagger UI) and /redoc from the copies in service/api/static/: FastAPI's defaults load their
    scripts from a public CDN, and the page is blank on a machine without internet."""
    from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
    from fastapi.staticfiles import StaticFiles

    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/docs", include_in_schema=False)
    async def swagger_ui():
        return documentation_headers(get_swagger_ui_html(
            openapi_url=app.openapi_url, title=f"{app.title}: API",
            swagger_js_url="/static/swagger-ui/swagger-ui-bundle.js", swagger_css_url="/static/swagger-ui/swagger-ui.css",
            swagger_favicon_url="/static/swagger-ui/favicon-32x32.png"))

    @app.get("/redoc", include_in_schema=False)
    async def redoc():
        return documentation_headers(get_redoc_html(
            openapi_url=app.openapi_url, title=f"{app.title}: API", redoc_js_url="/static/redoc/redoc.standalone.js",
            with_google_fonts=False, redoc_favicon_url="/static/swagger-ui/favicon-32x32.png"))


def documentation_headers(page):
    """A Content-Security-Policy for /docs and /redoc: scripts from this server and the page's own inline
    one (by its hash, so no injected script runs), no framing by another site (clickjacking). Their
    styles are inline (Swagger UI's and ReDoc's own), and ReDoc runs its search in a blob: worker."""
    import base64
    import hashlib
    import re

    inline = re.findall(rb"<script>(.*?)</script>", page.body, flags=re.S)
    hashes = " ".join(f"'sha256-{base64.b64encode(hashlib.sha256(s).digest()).decode()}'" for s in inline)
    page.headers["content-security-policy"] = (
        f"default-src 'self'; script-src 'self' {hashes}; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
        "worker-src 'self' blob:; connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'self'")
    page.headers["x-frame-options"] = "DENY"
    page.headers["x-content-type-options"] = "nosniff"
    return page


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # The database is migrated before the app serves (alembic upgrade head).
        app.state.context = ctx = open_context(settings, migrate=True)
        warm_up()
        machine_addresses()  # found once, now: a client from one of them is on this machine (not rate-limited)
        # the sync routes' worker threads: never fewer than the requests let in at once
        threads = anyio.to_thread.current_default_thread_limiter()
        threads.total_tokens = max(threads.total_tokens, settings.max_in_flight)
        # the requests each client address holds, counted in the store with every other worker process
        app.state.client_holds = holds = ClientHolds(ctx.store)
        holds.start()
        app.state.runner = None
        if settings.run_jobs:
            from service.runner.jobrunner import JobRunner

            app.state.runner = JobRunner(ctx.store, settings)
            app.state.runner.start()
        yield
        if app.state.runner is not None:
            app.state.runner.shutdown()
        holds.stop()
        ctx.close()

    # operationId = the route function's name (make_plan, list_jobs, ...): stable, and what a client
    # generated from the document calls its functions (FastAPI's default appends the path and method).
    app = FastAPI(title="hopper-rrt", version=__version__, lifespan=lifespan, dependencies=[Depends(load_session), Depends(reject_unknown_query)],
                  docs_url=None, redoc_url=None,  # served below from the package's own copies, not a CDN
                  generate_unique_id_function=lambda route: route.name,
                  description="Feedback motion planning of a spring-mass hopper by composing orbital Lyapunov "
                              "functions with RRT (Zamani, Galloway, Bhounsule, ICRA 2019): plan requests, "
                              "optimisation and training jobs, and the optimisation table.")
    app.state.settings = settings
    app.state.plan_rate_limit = PlanRateLimit(settings.plan_rate_limit, settings.failed_auth_limit)
    _documentation(app)
    app.include_router(health.router)
    for r in (plans.router, control.router, executions.router, jobs.router, table.router, policies.router,
              benchmarks.router, robots.router, terrains.router):
        app.include_router(r, dependencies=[ReadAccess])
    pages.mount(app)  # the dashboard under /ui
    # The last added is the outermost: an unknown Host is refused first, then one remote address holding
    # too many requests, then a body too large, or too slow, or nested too deep, and only then, with
    # its body in, a request counts in flight (stalled bodies hold no place there).
    app.add_middleware(InFlightLimit, limit=settings.max_in_flight)
    app.add_middleware(JsonDepthLimit, limit=settings.max_json_depth)
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    app.add_middleware(ClientLimit, settings=settings)
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=settings.allowed_hosts)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, exc: RequestValidationError):
        errors = [echoed({k: _clean(v) for k, v in e.items() if k not in ("ctx", "url")}) for e in exc.errors()]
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
        return _error_response(exc)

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
        return _error_response(translate(exc))  # the store down or busy, a refused checkpoint: their kinds

    for cls in (StoreError, CheckpointError):
        app.add_exception_handler(cls, _lower_layer_error)

    return app


def app_from_environment() -> FastAPI:
    """The app with the settings of the environment (HOPPER_*): what each uvicorn worker process builds."""
    return create_app(Settings())
