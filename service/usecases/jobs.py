"""Optimisation and training jobs: submit, run, resume, cancel, delete, inspect.

Every rule on a job request is checked here, before anything is stored or started, and is the
same for the CLI, the REST API and the pages: the job's size against HOPPER_MAX_JOB_SOLVES,
a limit cycle through every fixed point, bounds that make sense.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Callable, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from db.records import JobKind, JobRecord, JobStatus
from service.usecases.context import Context
from service.usecases.errors import Conflict, InvalidRequest, NotFound, WorkFailed, translate
from service.usecases.fields import Finite, Flag, Int, JsonId, Offset, Pair, Seed
from workers.reference_data import PAPER_FIXED_POINTS, PAPER_GRID


DEFAULT_THETA_BOUNDS = (-0.5, 1.0)  # = workers.trajopt.Bounds().theta (a test checks)
#: The most fixed points one job may name (each is checked for a limit cycle before it is stored).
MAX_FIXED_POINTS = 1000


# --------------------------------------------------------------------------- requests
class FixedGrid(BaseModel):
    """A grid of fixed points: n_xdot velocities in [xdot_lo, xdot_hi] x n_y heights in [y_lo, y_hi]."""

    model_config = ConfigDict(extra="forbid")

    xdot: tuple[Finite, Finite, Int] = Field(description="(lo, hi, n)")
    y: tuple[Finite, Finite, Int] = Field(description="(lo, hi, n)")

    @model_validator(mode="after")
    def _counts(self):
        for name, (lo, hi, n) in (("xdot", self.xdot), ("y", self.y)):
            if not 1 <= n <= MAX_FIXED_POINTS:
                raise ValueError(f"{name}: the number of points must lie in [1, {MAX_FIXED_POINTS}], got {n}")
            if lo > hi:
                raise ValueError(f"{name}: lo {lo:g} > hi {hi:g}")
        if self.xdot[2] * self.y[2] > MAX_FIXED_POINTS:
            raise ValueError(f"{self.xdot[2]} x {self.y[2]} fixed points: the most a job may have is {MAX_FIXED_POINTS}")
        return self

    def points(self) -> list[tuple[float, float]]:
        import numpy as np

        return [(float(a), float(b)) for a in np.linspace(self.xdot[0], self.xdot[1], self.xdot[2])
                for b in np.linspace(self.y[0], self.y[1], self.y[2])]


class OptimiseJobRequest(BaseModel):
    """The main job: fixed points x initial conditions, each solved for its optimal control."""

    # The JSON schema says what the validator checks: some fixed points must be named.
    model_config = ConfigDict(extra="forbid", json_schema_extra={"anyOf": [
        {"properties": {"paper": {"const": True}}, "required": ["paper"]},
        {"properties": {"fixed_points": {"minItems": 1}}, "required": ["fixed_points"]},
        {"properties": {"fixed_grid": {"type": "object"}}, "required": ["fixed_grid"]}]})

    paper: Flag = Field(False, description="the paper's 7 fixed points")
    fixed_points: list[Pair] = Field(default_factory=list, max_length=MAX_FIXED_POINTS,
                                     description="limit cycles' apex states (xdot m/s, y m)")
    fixed_grid: FixedGrid | None = Field(None, description="a grid of fixed points, added to fixed_points")
    grid: tuple[Annotated[Int, Field(ge=1)], Annotated[Int, Field(ge=1)]] = Field(PAPER_GRID, description="levels x angles of the ROA grid")
    levels: list[Finite] | None = Field(None, max_length=1000, description="explicit grid levels in [0, c] (with grid's angles)")
    random: Int | None = Field(None, ge=1, description="random initial conditions per fixed point instead of the grid")
    seed: Seed = 0
    alpha: Finite = Field(0.9, ge=0.0, le=1.0, description="required decay V_k+1 <= (1 - alpha) V_k")
    max_force: Finite = Field(10_000.0, ge=0.0, le=1e6, description="upper bound on P_c and P_r (N)")
    theta_bounds: tuple[Annotated[Finite, Field(gt=-1.57, lt=1.57)], Annotated[Finite, Field(gt=-1.57, lt=1.57)]] = \
        Field(DEFAULT_THETA_BOUNDS, description="foot angle bounds (rad); negative: the foot lands behind the mass")
    gradients: Literal["exact", "fd"] = Field("exact", description="exact: forward sensitivities of the model; "
                                               "fd: forward differences")
    chunk_size: Int = Field(35, ge=1, le=10_000, description="initial conditions per Ray task")

    @model_validator(mode="after")
    def _shape(self):
        if self.theta_bounds[0] > self.theta_bounds[1]:
            raise ValueError(f"theta_bounds: lo {self.theta_bounds[0]:g} > hi {self.theta_bounds[1]:g}")
        if self.grid[0] < 1 or self.grid[1] < 1:
            raise ValueError(f"grid needs at least 1 level and 1 angle, got {self.grid[0]}x{self.grid[1]}")
        if not (self.paper or self.fixed_points or self.fixed_grid):
            raise ValueError("give --paper, --fixed-point or --fixed-grid (in JSON: paper, fixed_points or fixed_grid)")
        return self

    def all_fixed_points(self) -> list[tuple[float, float]]:
        fps = [(float(a), float(b)) for a, b in self.fixed_points]
        if self.fixed_grid:
            fps += self.fixed_grid.points()
        if self.paper:
            fps = list(PAPER_FIXED_POINTS) + fps
        return list(dict.fromkeys(fps))[:MAX_FIXED_POINTS + 1]  # one over the limit is enough to refuse

    def n_per_fixed_point(self) -> int:
        if self.random is not None:
            return self.random
        return (len(self.levels) if self.levels else self.grid[0]) * self.grid[1]


class TrainJobRequest(BaseModel):
    """Fit the policy to the table of the given optimisation jobs (default: every job of the model)."""

    model_config = ConfigDict(extra="forbid")

    job_ids: list[JsonId] = Field(default_factory=list, max_length=1000)
    seed: Seed = 0
    epochs: Int = Field(1500, ge=1, le=100_000, description="Adam epochs (then L-BFGS)")
    ensemble: Int = Field(3, ge=1, le=20, description="networks averaged")


class JobsQuery(BaseModel):
    model_config = ConfigDict(extra="forbid")

    status: JobStatus | None = None
    kind: JobKind | None = None
    limit: int = Field(100, ge=1, le=1000)
    offset: Offset = 0


# --------------------------------------------------------------------------- views
class JobView(BaseModel):
    id: int
    kind: JobKind
    status: JobStatus
    parameters: dict
    n_total: int
    n_done: int
    n_infeasible: int = Field(description="rows done but infeasible")
    progress: float
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime
    error: str | None
    result: dict | None

    @classmethod
    def of(cls, job: JobRecord) -> "JobView":
        return cls(progress=job.progress, **{k: getattr(job, k) for k in (
            "id", "kind", "status", "parameters", "n_total", "n_done", "n_infeasible", "created_at", "started_at",
            "finished_at", "updated_at", "error", "result")})


class FixedPointReport(BaseModel):
    fixed_point_id: int
    xdot: float
    y: float
    theta_star: float
    n: int
    n_feasible: int
    mean_mcot: float | None
    solve_time: float
    paper_feasible: float | None = None
    paper_mean_mcot: float | None = None


class PaperComparison(BaseModel):
    """Our optimisation table beside the paper authors' (only for a job on the paper's grid)."""

    off_fixed_point: int
    feasible_off_fixed_point: float
    paper_feasible_off_fixed_point: float
    both_solved: int
    mcot_within_0p5pct: float
    mcot_ratio_median: float
    mcot_ratio_max: float
    paper_seconds: float


class JobReport(JobView):
    """A job, and for an optimisation its summary per fixed point (and the paper's figures beside it)."""

    fixed_points: list[FixedPointReport] = Field(default_factory=list)
    paper: PaperComparison | None = None
    solve_time: float = Field(0.0, description="solver seconds summed over the workers")


class JobAccepted(BaseModel):
    job_id: int
    status: JobStatus
    kind: JobKind
    n_total: int


class JobsPage(BaseModel):
    total: int
    limit: int
    offset: int
    items: list[JobView]


# --------------------------------------------------------------------------- submitting
def build_spec(ctx: Context, req: OptimiseJobRequest):
    """The job's OptimiseJobSpec, after every check; InvalidRequest names what is wrong."""
    from workers.jobspec import build_optimise_spec
    from workers.model import DEFAULT_PARAMS, bracket_limit_cycles

    fps = req.all_fixed_points()
    if len(fps) > MAX_FIXED_POINTS:
        raise InvalidRequest(f"the job names more than {MAX_FIXED_POINTS} fixed points; split it into several jobs")
    limit = ctx.settings.max_job_solves
    n_total = len(fps) * req.n_per_fixed_point()
    if n_total > limit:
        raise InvalidRequest(f"the job asks for {n_total:,} optimisations ({len(fps)} fixed points x "
                             f"{req.n_per_fixed_point():,}); the limit is {limit:,} (HOPPER_MAX_JOB_SOLVES)")
    missing = [b for b in bracket_limit_cycles(fps, DEFAULT_PARAMS) if isinstance(b, str)]
    if missing:
        more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
        raise InvalidRequest("; ".join(missing[:3]) + more)
    try:
        return build_optimise_spec(fixed_points=fps, grid=req.grid, levels=req.levels, random=req.random,
                                   seed=req.seed, alpha=req.alpha, max_force=req.max_force,
                                   theta_bounds=req.theta_bounds, gradients=req.gradients, chunk_size=req.chunk_size)
    except ValueError as exc:
        raise InvalidRequest(str(exc)) from None


def submit_optimise(ctx: Context, req: OptimiseJobRequest, *, run_here: bool = False) -> JobView:
    """Record an optimisation job. Queued for the API's job runner, or (run_here) already
    running, owned by the caller, who runs it next with run_job()."""
    spec = build_spec(ctx, req)
    status = JobStatus.RUNNING if run_here else JobStatus.QUEUED
    return JobView.of(ctx.store.create_job(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total,
                                           status=status))


def submit_train(ctx: Context, req: TrainJobRequest, *, run_here: bool = False) -> JobView:
    from workers.jobspec import TrainConfig, TrainJobSpec

    for j in req.job_ids:
        job = ctx.store.get_job(j)
        if job is None or job.kind != JobKind.OPTIMISE:
            raise InvalidRequest(f"no optimisation job with id {j}")
    if not req.job_ids and ctx.store.count_jobs(kind=JobKind.OPTIMISE) == 0:
        raise Conflict("no optimisation job to train on: run `hopper optimise` (or POST /jobs/optimise) first")
    spec = TrainJobSpec(job_ids=list(req.job_ids), checkpoint_dir=ctx.settings.checkpoint_dir,
                        config=TrainConfig(seed=req.seed, epochs=req.epochs, ensemble=req.ensemble))
    status = JobStatus.RUNNING if run_here else JobStatus.QUEUED
    return JobView.of(ctx.store.create_job(kind=JobKind.TRAIN, parameters=spec.as_dict(), n_total=1, status=status))


# --------------------------------------------------------------------------- running
def run_job(ctx: Context, job_id: int, *, on_progress: Callable | None = None, log=lambda msg: None):
    """Run a stored job here, to its end (the CLI's way; the API hands it to Ray instead).

    Returns the kind's outcome; WorkFailed when the job failed (its row says why), Conflict
    when it was cancelled meanwhile. KeyboardInterrupt marks it cancelled and propagates."""
    from workers.fanout import JobCancelled, JobFailed
    from workers.jobs import run_stored_job

    require_job(ctx, job_id)
    try:
        return run_stored_job(ctx.store, job_id, on_progress=on_progress, ray_address=ctx.settings.ray_address,
                              num_cpus=ctx.settings.ray_num_cpus, log=log)
    except JobCancelled as exc:
        raise Conflict(str(exc)) from None
    except JobFailed as exc:
        raise WorkFailed(f"job {job_id} failed: {exc}") from None
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        known = translate(exc)
        if known is None:
            raise
        raise WorkFailed(f"job {job_id} failed: {known}") from None


def run_stored_job_task(database_url: str, job_id: int, db_retry_seconds: float = 30.0) -> str:
    """What the API's job runner hands to Ray: run the stored job in a Ray worker; returns its status."""
    from db.store import Store
    from workers.jobs import run_stored_job

    store = Store(database_url, retry_seconds=db_retry_seconds)
    try:
        try:
            run_stored_job(store, job_id)
        except Exception:
            pass  # the job's row holds the error; the runner reads the status
        return store.require_job(job_id).status.value
    finally:
        store.close()


def require_job(ctx: Context, job_id: int) -> JobRecord:
    job = ctx.store.get_job(job_id)
    if job is None:
        raise NotFound(f"no job with id {job_id}")
    return job


def prepare_resume(ctx: Context, job_id: int, *, queue: bool) -> JobView:
    """Make an optimisation job runnable again: queued for the runner (queue) or running here.

    A job another process is running (and whose progress has not stalled) cannot be resumed by
    the API; the CLI's --resume takes over any job, as a user who killed a driver expects."""
    job = require_job(ctx, job_id)
    if job.kind != JobKind.OPTIMISE:
        raise Conflict(f"job {job_id} is a {job.kind.value} job; only optimisation jobs resume")
    if queue:
        if job.status == JobStatus.COMPLETED:
            raise Conflict(f"job {job_id} is completed: nothing to resume")
        if not ctx.store.transition_job(job_id, from_status=[JobStatus.CANCELLED, JobStatus.FAILED],
                                        to_status=JobStatus.QUEUED, error=None):
            raise Conflict(f"job {job_id} is {job.status.value}: only cancelled or failed jobs can be resumed")
    else:
        ctx.store.update_job(job_id, status=JobStatus.RUNNING, error=None)
    return JobView.of(ctx.store.require_job(job_id))


def cancel_job(ctx: Context, job_id: int) -> JobView:
    """Cancel a queued or running job: its Ray tasks stop, its rows stay, it can be resumed."""
    job = require_job(ctx, job_id)
    if job.status == JobStatus.CANCELLED:
        return JobView.of(job)
    if not ctx.store.transition_job(job_id, from_status=[JobStatus.QUEUED, JobStatus.RUNNING],
                                    to_status=JobStatus.CANCELLED, error="cancelled on request; resume to finish"):
        raise Conflict(f"job {job_id} is {ctx.store.require_job(job_id).status.value}: nothing to cancel")
    return JobView.of(ctx.store.require_job(job_id))


class Deleted(BaseModel):
    job_id: int
    samples_deleted: int


def delete_job(ctx: Context, job_id: int) -> Deleted:
    """Delete a finished (completed, failed) or cancelled job and its rows, in one transaction."""
    job = require_job(ctx, job_id)
    n = ctx.store.delete_job(job_id, statuses=[JobStatus.COMPLETED, JobStatus.FAILED, JobStatus.CANCELLED])
    if n is None:
        raise Conflict(f"job {job_id} is {job.status.value}: cancel it before deleting it")
    return Deleted(job_id=job_id, samples_deleted=n)


# --------------------------------------------------------------------------- inspecting
def list_jobs(ctx: Context, query: JobsQuery = JobsQuery()) -> JobsPage:
    status = [query.status] if query.status else None
    items = ctx.store.list_jobs(kind=query.kind, status=status, limit=query.limit, offset=query.offset)
    return JobsPage(total=ctx.store.count_jobs(kind=query.kind, status=status), limit=query.limit,
                    offset=query.offset, items=[JobView.of(j) for j in items])


def job_report(ctx: Context, job_id: int) -> JobReport:
    """A job with, for an optimisation, its summary per fixed point and (on the paper's grid) the
    comparison with the paper's table."""
    from workers.jobspec import OptimiseJobSpec
    from workers.reference_data import PAPER_SECONDS
    from workers.reference_data.compare import compare_with_paper, is_paper_grid

    job = require_job(ctx, job_id)
    view = JobView.of(job).model_dump()
    if job.kind != JobKind.OPTIMISE:
        return JobReport(**view)
    summary = ctx.store.job_summary(job_id=job_id)
    comparison = None
    if summary and is_paper_grid(OptimiseJobSpec.from_dict(job.parameters)):
        comparison = compare_with_paper(ctx.store.export_rows(job_id=job_id))
    per_fp = (comparison or {}).get("per_fixed_point", {})
    fps = [FixedPointReport(**{k: getattr(s, k) for k in FixedPointReport.model_fields if hasattr(s, k)},
                            paper_feasible=per_fp.get((s.xdot, s.y), {}).get("paper_feasible"),
                            paper_mean_mcot=per_fp.get((s.xdot, s.y), {}).get("paper_mean_mcot")) for s in summary]
    paper = None
    if comparison:
        paper = PaperComparison(paper_seconds=PAPER_SECONDS, **{k: comparison[k] for k in PaperComparison.model_fields
                                                                 if k != "paper_seconds"})
    return JobReport(**view, fixed_points=fps, paper=paper, solve_time=sum(s.solve_time for s in summary))


__all__ = ["Deleted", "FixedGrid", "JobAccepted", "JobReport", "JobView", "JobsPage", "JobsQuery", "OptimiseJobRequest",
           "TrainJobRequest", "build_spec", "cancel_job", "delete_job", "job_report", "list_jobs", "prepare_resume",
           "require_job", "run_job", "run_stored_job_task", "submit_optimise", "submit_train"]