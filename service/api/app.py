"""The FastAPI application factory."""

from __future__ import annotations

from contextlib import asynccontextmanager

import math

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from db.store import Store, StoreError
from service.api.deps import PolicyCache
from service.api.routes import health, jobs, plan, policies, samples
from service.settings import Settings
from workers.policy import CheckpointError


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # The database is migrated before the app serves (alembic upgrade head).
        app.state.store = Store(settings.database_url, migrate=True)
        app.state.policies = PolicyCache(app.state.store)
        app.state.runner = None
        if settings.run_jobs:
            from service.jobrunner import JobRunner

            app.state.runner = JobRunner(app.state.store, settings)
            app.state.runner.start()
        yield
        if app.state.runner is not None:
            app.state.runner.shutdown()
        app.state.store.close()

    app = FastAPI(title="hopper-rrt", version="0.1.0", lifespan=lifespan,
                  description="Feedback motion planning of a spring-mass hopper by composing orbital Lyapunov "
                              "functions with RRT (Zamani, Galloway, Bhounsule, ICRA 2019): plan requests, "
                              "optimisation and training jobs, and the optimisation table.")
    app.state.settings = settings
    for r in (health.router, plan.router, jobs.router, samples.router, policies.router):
        app.include_router(r)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, exc: RequestValidationError):
        # As FastAPI's own handler, but NaN/inf inputs are echoed as text (JSON has no such numbers).
        def clean(v):
            if isinstance(v, float) and not math.isfinite(v):
                return str(v)
            if isinstance(v, (list, tuple)):
                return [clean(x) for x in v]
            if isinstance(v, dict):
                return {k: clean(x) for k, x in v.items()}
            return v

        errors = [{k: clean(v) for k, v in e.items() if k != "ctx"} for e in exc.errors()]
        return JSONResponse(status_code=422, content={"detail": jsonable_encoder(errors)})

    @app.exception_handler(StoreError)
    async def _store_error(_request: Request, exc: StoreError):
        return JSONResponse(status_code=503, content={"detail": str(exc)})

    @app.exception_handler(CheckpointError)
    async def _checkpoint_error(_request: Request, exc: CheckpointError):
        return JSONResponse(status_code=503, content={"detail": str(exc)})

    return app
