"""The dashboard under /ui: server-rendered pages (Jinja2) over the same use cases as the REST API.

A page reads through a use case and renders; everything that changes state is done by the page's
script calling the REST routes themselves (with the session's CSRF header), so a rule lives in
one place. Nothing a page loads comes from another origin (the Content-Security-Policy says so to
the browser too): Plotly and the pages' own script and styles are in service/api/static/.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated
from urllib.parse import quote, urlencode

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse
from fastapi.security import HTTPAuthorizationCredentials
from fastapi.templating import Jinja2Templates
from pydantic import BaseModel, ConfigDict, Field, SecretStr

from db.records import JobKind, JobStatus
import service.api.routes  # noqa: F401  (registers the {name:id} path convertor first)
from service.api.deps import ContextDep, for_reader, page_for_reader
from service.api.access import _bearer, authenticated, require_same_site, token_matches
from service.api.rate_limits import rate_limited
from service.api.sessions import CSRF_HEADER, SESSION_COOKIE, csrf_token, has_session, revoke_session, session_value
from service.usecases import benchmarks, executions, funnels, inspection, jobs, plans, robots
from service.usecases.fields import Id, Offset

#: A page's ?robot= filter: a stored robot's name (404 otherwise), or none for every robot's rows.
RobotFilter = Annotated[robots.RobotName | None, Query()]

TEMPLATES = Jinja2Templates(directory=Path(__file__).parent / "templates")  # autoescape on (.html)
# JSON shown as text (escaped like any other text); |tojson is for data handed to the page's script
TEMPLATES.env.filters["failure"] = executions.failure_label  # a summary's failures key as people read it (hit_ground)
TEMPLATES.env.filters["pretty"] = lambda v: json.dumps(v, indent=2, sort_keys=True, ensure_ascii=False)
#: No script, style, image or connection from another origin; no inline script (an injected <script> is inert).
CSP = ("default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; "
       "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'self'")
PAGE_ROWS = 50


class _LoginFirst(Exception):
    def __init__(self, path: str):
        self.path = path


async def page_access(request: Request,
                      credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """With HOPPER_API_TOKEN_READS a page needs the session (or the token): else the login page."""
    if request.app.state.settings.api_token_reads and not authenticated(request, credentials):
        raise _LoginFirst(request.url.path + (f"?{request.url.query}" if request.url.query else ""))


router = APIRouter(prefix="/ui", include_in_schema=False)
pages = APIRouter(prefix="/ui", include_in_schema=False, dependencies=[Depends(page_access)])


def login_redirect(_request: Request, exc: _LoginFirst) -> RedirectResponse:
    return RedirectResponse(f"/ui/login?next={quote(exc.path)}", status_code=303)


def render(request: Request, template: str, title: str, **values) -> HTMLResponse:
    settings = request.app.state.settings
    session = has_session(request)
    # every page shows a row's robot by name and offers the stored robots in its filters and forms
    robot_names = robots.robot_names(request.app.state.context)
    response = TEMPLATES.TemplateResponse(request, template, {
        "title": title, "token_set": settings.api_token is not None, "logged_in": session,
        "csrf": csrf_token(settings) if session else "", "csrf_header": CSRF_HEADER,
        "nav": request.url.path, "robot_names": robot_names, "robot": None, **values})
    response.headers["content-security-policy"] = CSP
    response.headers["x-content-type-options"] = "nosniff"
    response.headers["cache-control"] = "no-store"
    return response


# --------------------------------------------------------------------------- session
class Login(BaseModel):
    model_config = ConfigDict(extra="forbid")
    token: SecretStr = Field(max_length=1000)


@router.get("", response_class=HTMLResponse)
async def home() -> RedirectResponse:
    return RedirectResponse("/ui/jobs", status_code=307)


@router.get("/login", response_class=HTMLResponse)
def login_page(request: Request, next: Annotated[str, Query(max_length=500)] = "/ui/jobs") -> HTMLResponse:
    return render(request, "login.html", "Log in", next=next if next.startswith("/ui") else "/ui/jobs")


@router.post("/session", dependencies=[Depends(require_same_site), rate_limited("login")])
async def log_in(body: Login, request: Request) -> JSONResponse:
    """Trade the token for the pages' session cookie (the token itself is never stored by the browser)."""
    settings = request.app.state.settings
    if settings.api_token is None:
        raise HTTPException(409, "this server has no token (HOPPER_API_TOKEN): nothing to log in to")
    matched = token_matches(settings, body.token.get_secret_value())
    await request.app.state.plan_rate_limit.token_checked(request, matched)  # a guess: HOPPER_FAILED_AUTH_LIMIT
    if not matched:
        raise HTTPException(401, "wrong token")
    response = JSONResponse({"logged_in": True})
    response.set_cookie(SESSION_COOKIE, session_value(settings), httponly=True, samesite="strict", path="/",
                        secure=request.url.scheme == "https", max_age=settings.session_max_age_seconds)
    return response


@router.delete("/session", dependencies=[Depends(require_same_site)])
async def log_out(request: Request) -> JSONResponse:
    """Forget the session: the browser's cookie is deleted and its id revoked, so a copy of it is refused too."""
    await revoke_session(request)
    response = JSONResponse({"logged_in": False})
    response.delete_cookie(SESSION_COOKIE, path="/")
    return response


# --------------------------------------------------------------------------- jobs
@pages.get("/jobs", response_class=HTMLResponse)
def jobs_page(request: Request, ctx: ContextDep, kind: JobKind | None = None, status: JobStatus | None = None,
              robot: RobotFilter = None, offset: Offset = 0, fragment: bool = False) -> HTMLResponse:
    page = jobs.list_jobs(ctx, jobs.JobsQuery(kind=kind, status=status, robot=robot, limit=PAGE_ROWS, offset=offset))
    page = page_for_reader(request, page)
    return render(request, "jobs_rows.html" if fragment else "jobs.html", "Jobs", page=page, kind=kind, robot=robot,
                  status=status, kinds=list(JobKind), statuses=list(JobStatus), train_defaults=jobs.TrainJobRequest())


@pages.get("/jobs/{job_id:id}", response_class=HTMLResponse)
def job_page(job_id: Id, request: Request, ctx: ContextDep, fixed_point_id: Id | None = None,
             fragment: bool = False) -> HTMLResponse:
    report = for_reader(request, jobs.job_report(ctx, job_id))
    chosen = fixed_point_id or (report.fixed_points[0].fixed_point_id if report.fixed_points else None)
    rows, total = inspection.fixed_point_rows(ctx, job_id, chosen) if chosen and not fragment else ([], 0)
    scatter = [{"xdot": r.xdot, "y": r.y, "mcot": r.step_mcot, "feasible": r.feasible, "status": r.status,
                "theta": r.theta, "p_c": r.p_c, "p_r": r.p_r, "v_next": r.v_next, "id": r.id} for r in rows]
    chosen_fp = next((f for f in report.fixed_points if f.fixed_point_id == chosen), None)
    outcomes = inspection.job_outcomes(ctx, job_id) if report.kind == JobKind.OPTIMISE else []
    return render(request, "job_rows.html" if fragment else "job.html", f"Job {job_id}", job=report, outcomes=outcomes,
                  chosen=chosen_fp, scatter={"rows": scatter, "total": total, "ellipse": inspection.ellipse_of(report),
                                             "fixed_point": [chosen_fp.xdot, chosen_fp.y] if chosen_fp else None})


# --------------------------------------------------------------------------- the table
@pages.get("/table", response_class=HTMLResponse)
def table_page(request: Request, ctx: ContextDep, query: Annotated[inspection.SamplesQuery, Query()]) -> HTMLResponse:
    page = inspection.samples(ctx, query)
    filters = {k: str(v).lower() if isinstance(v, bool) else v
               for k, v in query.model_dump(include=set(inspection.ExportQuery.model_fields)).items() if v is not None}
    keep = {**filters, "order": query.order, "limit": query.limit}
    return render(request, "table.html", "Optimisation table", page=page, query=query,
                  orders=inspection.SAMPLE_ORDER_LABELS, qs=urlencode(keep) + "&", csv_qs=urlencode(filters))


# --------------------------------------------------------------------------- policies
@pages.get("/policies", response_class=HTMLResponse)
def policies_page(request: Request, ctx: ContextDep, robot: RobotFilter = None, offset: Offset = 0) -> HTMLResponse:
    page = inspection.list_policies(ctx, inspection.PoliciesQuery(robot=robot, limit=PAGE_ROWS, offset=offset))
    validation = {p.id: p.meta.get("validation") or [] for p in page.items}
    latest = {rid: ctx.store.policies.latest_id(robot_id=rid) for rid in robots.robot_names(ctx)}  # per robot
    return render(request, "policies.html", "Policies", page=page, latest=latest, robot=robot,
                  bins=inspection.FIG5_BIN_LABELS, page_validation=validation,
                  funnels={p.id: funnels.funnel_summary(ctx, p.id) for p in page.items})


# --------------------------------------------------------------------------- planning
@pages.get("/plan", response_class=HTMLResponse)
def plan_page(request: Request, ctx: ContextDep, plan_id: Id | None = None, robot: RobotFilter = None) -> HTMLResponse:
    plan = plans.get_plan(ctx, plan_id, include_tree=True).model_dump(mode="json") if plan_id else None
    if plan is not None:  # a stored plan is shown on its own robot's plane
        robot = robots.robot_names(ctx).get(ctx.store.plans.get(plan_id).robot_id, robot)
    _, chosen = robots.require_robot(ctx, robot)
    start, goal = benchmarks.scenario_on(benchmarks.SCENARIO_NAMES[0], chosen)  # the paper's first, on the robot
    # a plan on a terrain is drawn over its ground (its figure); the (xdot, y) plane is for flat plans
    terrain_plan = plan if plan is not None and plan.get("terrain_id") is not None else None
    return render(request, "plan.html", "Plan", plan=None if terrain_plan else plan, terrain_plan=terrain_plan,
                  space=plans.plane(chosen), planners=plans.PLANNER_NAMES, controllers=executions.CONTROLLER_NAMES,
                  terrain_controllers=executions.TERRAIN_PLAN_CONTROLLER_NAMES,
                  plants=executions.PLANT_NAMES, robot=chosen.name, start=start, goal=goal)


@pages.get("/plans", response_class=HTMLResponse)
def plans_page(request: Request, ctx: ContextDep, found: bool | None = None, robot: RobotFilter = None,
               offset: Offset = 0) -> HTMLResponse:
    page = plans.list_plans(ctx, plans.PlansQuery(found=found, robot=robot, limit=PAGE_ROWS, offset=offset))
    return render(request, "plans.html", "Plans", page=page, found=found, robot=robot,
                  outcomes=plans.plan_outcomes(ctx, robot))


@pages.get("/executions", response_class=HTMLResponse)
def executions_page(request: Request, ctx: ContextDep, plan_id: Id | None = None, robot: RobotFilter = None,
                    offset: Offset = 0) -> HTMLResponse:
    page = executions.list_executions(ctx, executions.ExecutionsQuery(plan_id=plan_id, robot=robot, limit=PAGE_ROWS,
                                                                      offset=offset))
    return render(request, "executions.html", "Executions", page=page, plan_id=plan_id, robot=robot)


def _execution_data(ctx, execution_id: int) -> dict:
    ex = executions.get_execution(ctx, execution_id, include_trials=True)
    plan = plans.get_plan(ctx, ex.plan_id).model_dump(mode="json")
    # on a terrain (a terrain plan's view names it): its figure and animations (trial 0, and the first that failed)
    failed = next((k for k, t in enumerate(ex.trials or []) if not t.success), None)
    return {"execution": ex.model_dump(mode="json"), "plan": plan, "terrain": plan.get("terrain_id") is not None,
            "animated": sorted({0, failed} - {None}) if ex.trials else []}


def _space_of_execution(ctx, data: dict) -> dict:
    """The plane an execution is drawn on: its robot's."""
    return plans.plane(robots.robot_by_id(ctx, data["execution"]["robot_id"]))


@pages.get("/executions/{execution_id:id}", response_class=HTMLResponse)
def execution_page(execution_id: Id, request: Request, ctx: ContextDep) -> HTMLResponse:
    data = _execution_data(ctx, execution_id)
    return render(request, "execution.html", f"Execution {execution_id}", runs=[data],
                  space=_space_of_execution(ctx, data))


@pages.get("/compare", response_class=HTMLResponse)
def compare_page(request: Request, ctx: ContextDep, a: Id, b: Id) -> HTMLResponse:
    runs = [_execution_data(ctx, a), _execution_data(ctx, b)]
    return render(request, "execution.html", f"Executions {a} and {b}", runs=runs, space=_space_of_execution(ctx, runs[0]))


# --------------------------------------------------------------------------- planner comparison
@pages.get("/benchmark", response_class=HTMLResponse)
def benchmark_page(request: Request, ctx: ContextDep, benchmark_id: Id | None = None,
                   robot: RobotFilter = None) -> HTMLResponse:
    listing = benchmarks.list_benchmarks(ctx, robot=robot)
    chosen = benchmark_id or (listing[0].id if listing else None)
    report = benchmarks.benchmark_report(ctx, chosen) if chosen else None
    return render(request, "benchmark.html", "Planner benchmark", benchmarks=listing,
                  report=report.model_dump(mode="json") if report else None, scenarios=benchmarks.SCENARIO_NAMES,
                  planners=plans.PLANNER_NAMES, robot=robot)


def mount(app) -> None:
    """The pages and their login redirect on the app."""
    app.include_router(router)
    app.include_router(pages)
    app.add_exception_handler(_LoginFirst, login_redirect)


__all__ = ["CSP", "mount"]
