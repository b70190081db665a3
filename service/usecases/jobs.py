"""Jobs: submit, resume, cancel, delete, inspect (the flows); running them is the runner's (service/runner/).

Every rule on a job request is checked here or in its model (job_requests.py), before anything is
stored or started, and is the same for the CLI, the REST API and the pages: the job's size against
HOPPER_MAX_JOB_SOLVES, a limit cycle through every fixed point, bounds that make sense. What the
flows answer is in job_views.py.
"""

from __future__ import annotations

from db import PAPER_ROBOT_ID
from db.records import JobKind, JobRecord, JobStatus
from service.provenance import provenance
from service.usecases.context import Context
from service.usecases.errors import Conflict, InvalidRequest, NotFound
from service.usecases.job_requests import (DEFAULT_CHUNK_SIZE, DEFAULT_MAX_FORCE, DEFAULT_THETA_BOUNDS,
                                           MAX_FIXED_POINTS, FixedGrid, JobsQuery, OptimiseJobRequest,
                                           TrainJobRequest, FunnelsJobRequest)
from service.usecases.robots import require_robot, robot_id_of
from workers.model.robot import DEFAULT_ROBOT, PAPER, Robot
from service.usecases.job_views import (Deleted, FixedPointReport, JobAccepted, JobReport, JobsPage, JobView,
                                        PaperComparison)


# --------------------------------------------------------------------------- submitting
def check_job_size(ctx: Context, n_fixed_points: int, per_fixed_point: int, what: str) -> None:
    """InvalidRequest when a job's solves (fixed points x solves per point) exceed HOPPER_MAX_JOB_SOLVES:
    the same ceiling for every kind of job that fans out over fixed points."""
    limit = ctx.settings.max_job_solves
    n_total = n_fixed_points * per_fixed_point
    if n_total > limit:
        raise InvalidRequest(f"the job asks for {n_total:,} {what} ({n_fixed_points} fixed points x "
                             f"{per_fixed_point:,}); the limit is {limit:,} (HOPPER_MAX_JOB_SOLVES)")


def build_spec(ctx: Context, req: OptimiseJobRequest, robot: Robot = PAPER, robot_id: int = PAPER_ROBOT_ID):
    """The job's OptimiseJobSpec for `robot` (the request's, resolved; robot_id its row), after every check;
    InvalidRequest names what is wrong."""
    from dataclasses import asdict

    from workers.jobspec import build_optimise_spec
    from workers.model import LIMIT_CYCLE_VERSION

    fps = req.all_fixed_points(robot)
    if len(fps) > MAX_FIXED_POINTS:
        raise InvalidRequest(f"the job names more than {MAX_FIXED_POINTS} fixed points; split it into several jobs")
    sampler = req.sampler()
    check_job_size(ctx, len(fps), sampler.count, "optimisations")
    # a fixed point whose cycle the store holds has one: only the others are scanned (the scan loads the kernels)
    stored = ctx.store.fixed_points.stored_cycles(fps, params=asdict(robot.params), robot_id=robot_id,
                                                  cycle_version=LIMIT_CYCLE_VERSION)
    unknown = [fp for fp in fps if (float(fp[0]), float(fp[1])) not in stored]
    missing = []
    if unknown:
        from workers.model import bracket_limit_cycles  # the reference step and numba: loaded for a scan only

        missing = [b for b in bracket_limit_cycles(unknown, robot.params) if isinstance(b, str)]
    if missing:
        more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
        raise InvalidRequest("; ".join(missing[:3]) + more)
    try:
        return build_optimise_spec(fixed_points=fps, sampler=sampler, alpha=req.alpha, max_force=req.max_force,
                                   theta_bounds=req.theta_bounds, gradients=req.gradients, chunk_size=req.chunk_size,
                                   robot=robot, solver=req.solver)
    except ValueError as exc:
        raise InvalidRequest(str(exc)) from None


def submit_optimise(ctx: Context, req: OptimiseJobRequest, *, run_here: bool = False) -> JobView:
    """Record an optimisation job. Queued for the API's job runner, or (run_here) already
    running, owned by the caller, who runs it next with service.runner.drivers.run_job()."""
    robot_id, robot = require_robot(ctx, req.robot)
    spec = build_spec(ctx, req, robot, robot_id)
    status = JobStatus.RUNNING if run_here else JobStatus.QUEUED
    return JobView.model_validate(ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total,
                                           status=status, provenance=provenance(), robot_id=robot_id))


def submit_train(ctx: Context, req: TrainJobRequest, *, run_here: bool = False) -> JobView:
    from workers.jobspec import TrainConfig, TrainJobSpec

    robot_id, robot = require_robot(ctx, req.robot)
    job_ids = list(dict.fromkeys(req.job_ids))  # a job named twice is one table (and one lookup: 1000 took > 10 s)
    for j in job_ids:
        job = ctx.store.jobs.get(j)
        if job is None or job.kind != JobKind.OPTIMISE:
            raise NotFound(f"no optimisation job with id {j}")
        if job.robot_id != robot_id:
            raise Conflict(f"optimisation job {j} belongs to another robot than {robot.name!r}: a policy is trained on "
                           f"one robot's rows (name that robot, or jobs of {robot.name!r}: GET /jobs?robot={robot.name})")
    if not job_ids and ctx.store.jobs.count(kind=JobKind.OPTIMISE, robot_id=robot_id) == 0:
        of, flag = ("", "") if robot.name == DEFAULT_ROBOT else (f" for the robot {robot.name!r}", f" --robot {robot.name}")
        raise Conflict(f"no optimisation job to train on{of}: run `hopper optimise{flag}` (or POST /jobs/optimise) "
                       "first")
    spec = TrainJobSpec(job_ids=job_ids, checkpoint_dir=ctx.settings.checkpoint_dir,
                        config=TrainConfig(seed=req.seed, epochs=req.epochs, ensemble=req.ensemble,
                                           max_rows=req.sample, cpus=req.cpus),
                        verify_funnels=req.verify_funnels, funnel_samples=req.funnel_samples,
                        funnel_method=req.funnel_method)
    status = JobStatus.RUNNING if run_here else JobStatus.QUEUED
    return JobView.model_validate(ctx.store.jobs.create(kind=JobKind.TRAIN, parameters=spec.as_dict(), n_total=1, status=status,
                                                        provenance=provenance(), robot_id=robot_id))


def submit_funnels(ctx: Context, req: FunnelsJobRequest, *, run_here: bool = False) -> JobView:
    """Queue (or start here) the verification of a policy's funnels; the latest valid policy by default."""
    from workers.funnels import policy_fixed_points, submit_funnels_job

    robot_id, robot = require_robot(ctx, req.robot)
    pid = req.policy_id if req.policy_id is not None else ctx.store.policies.latest_id(robot_id=robot_id)
    policy = ctx.store.policies.get(pid, with_checkpoint=False) if pid is not None else None
    if policy is None:
        of, flag = ("", "") if robot.name == DEFAULT_ROBOT else (f" of the robot {robot.name!r}", f" --robot {robot.name}")
        raise NotFound(f"no policy with id {req.policy_id}" if req.policy_id is not None else
                       f"no trained policy{of}: run `hopper train{flag}` (or POST /jobs/train) first")
    ctx.policies.check_robot(policy.id, policy.robot_id, robot_id, robot.name)  # another robot's policy: Conflict
    fps = req.fixed_points or policy_fixed_points(ctx.store, policy.id)
    check_job_size(ctx, len(fps), req.n, "simulated states")
    try:
        job_id = submit_funnels_job(ctx.store, policy.id, controller=req.controller, fixed_points=fps,
                                    provenance=provenance(), n=req.n, seed=req.seed, c=req.c)
    except ValueError as exc:
        raise InvalidRequest(str(exc)) from None
    if run_here:
        ctx.store.jobs.update(job_id, status=JobStatus.RUNNING)
    return JobView.model_validate(ctx.store.jobs.require(job_id))


# --------------------------------------------------------------------------- the job's row
def require_job(ctx: Context, job_id: int) -> JobRecord:
    job = ctx.store.jobs.get(job_id)
    if job is None:
        raise NotFound(f"no job with id {job_id}")
    return job


def prepare_resume(ctx: Context, job_id: int, *, queue: bool) -> JobView:
    """Make an optimisation or funnels job runnable again: queued for the runner (queue) or held to run here.

    A completed job is refused by the API (queue) and handed back unchanged here: the caller runs nothing. Here,
    the job is held in one statement with this process's name and a fresh heartbeat (so a runner polling
    meanwhile does not take it too); a running job whose driver still beats is refused: two drivers would
    run it twice."""
    job = require_job(ctx, job_id)
    if job.kind not in (JobKind.OPTIMISE, JobKind.FUNNELS):
        raise Conflict(f"job {job_id} is a {job.kind.value} job; only optimisation and funnels jobs resume")
    if job.kind == JobKind.FUNNELS:
        pid = job.parameters.get("policy_id")
        if ctx.store.policies.get(pid, with_checkpoint=False) is None:
            raise Conflict(f"job {job_id} verifies policy {pid}, which no longer exists: nothing to resume")
    if job.status == JobStatus.COMPLETED:
        if queue:
            raise Conflict(f"job {job_id} is completed: nothing to resume")
        return JobView.model_validate(job)
    if queue:
        if not ctx.store.jobs.transition(job_id, from_status=[JobStatus.CANCELLED, JobStatus.FAILED],
                                        to_status=JobStatus.QUEUED, error=None):
            raise Conflict(f"job {job_id} is {job.status.value}: only cancelled or failed jobs can be resumed")
        return JobView.model_validate(ctx.store.jobs.require(job_id))
    _hold_here(ctx, job_id)
    return JobView.model_validate(ctx.store.jobs.require(job_id))


def _hold_here(ctx: Context, job_id: int) -> None:
    """Hold the job for a driver in this process (its name, a fresh heartbeat): a queued, cancelled or failed job
    at once, a running one only once its driver has been silent for stale_job_seconds (compare-and-set: of this
    and a runner, one wins). Conflict naming the driver that holds it otherwise."""
    import os
    import socket
    from datetime import datetime, timezone

    # the name the driver of this process beats with (workers.jobs.driver_name, which use cases do not import)
    me, stale = f"{socket.gethostname()}/{os.getpid()}", ctx.settings.stale_job_seconds
    for _ in range(3):  # the job may move between the read and the statement: read it again
        job = require_job(ctx, job_id)
        if job.status == JobStatus.COMPLETED:
            return
        if job.status == JobStatus.RUNNING:
            if ctx.store.jobs.take_over(job_id, me, silent_for=stale):
                return
            job = require_job(ctx, job_id)
            if job.status == JobStatus.RUNNING:
                ago = (datetime.now(timezone.utc) - (job.heartbeat_at or job.updated_at)).total_seconds()
                raise Conflict(
                    f"job {job_id} is running on {job.runner or 'another process'}, whose driver beat {ago:.0f} s "
                    f"ago: a second driver would "
                    f"run it twice. Cancel it first (hopper jobs cancel {job_id}) and resume it, or, if that "
                    f"driver is dead, resume it once it has been silent for {stale:g} s (HOPPER_STALE_JOB_SECONDS)")
            continue
        if ctx.store.jobs.transition(job_id, from_status=[JobStatus.QUEUED, JobStatus.CANCELLED, JobStatus.FAILED],
                                     to_status=JobStatus.RUNNING, error=None, runner=me,
                                     heartbeat_at=datetime.now(timezone.utc)):
            return
    raise Conflict(f"job {job_id} keeps changing status (another process is moving it): try again")


def cancel_job(ctx: Context, job_id: int) -> JobView:
    """Cancel a queued or running job: its Ray tasks stop, its rows stay, it can be resumed."""
    job = require_job(ctx, job_id)
    if job.status == JobStatus.CANCELLED:
        return JobView.model_validate(job)
    if not ctx.store.jobs.transition(job_id, from_status=[JobStatus.QUEUED, JobStatus.RUNNING],
                                    to_status=JobStatus.CANCELLED, error="cancelled on request; resume to finish"):
        raise Conflict(f"job {job_id} is {ctx.store.jobs.require(job_id).status.value}: nothing to cancel")
    return JobView.model_validate(ctx.store.jobs.require(job_id))


def delete_job(ctx: Context, job_id: int) -> Deleted:
    """Delete a finished (completed, failed) or cancelled job and its rows, in one transaction."""
    job = require_job(ctx, job_id)
    n = ctx.store.jobs.delete(job_id, statuses=[JobStatus.COMPLETED, JobStatus.FAILED, JobStatus.CANCELLED])
    if n is None:
        raise Conflict(f"job {job_id} is {job.status.value}: cancel it before deleting it")
    return Deleted(job_id=job_id, samples_deleted=n)


# --------------------------------------------------------------------------- inspecting
def list_jobs(ctx: Context, query: JobsQuery = JobsQuery()) -> JobsPage:
    status = [query.status] if query.status else None
    robot_id = robot_id_of(ctx, query.robot)
    items = ctx.store.jobs.list(kind=query.kind, status=status, limit=query.limit, offset=query.offset, robot_id=robot_id)
    return JobsPage.of(query, [JobView.model_validate(j) for j in items],
                       ctx.store.jobs.count(kind=query.kind, status=status, robot_id=robot_id))


def job_report(ctx: Context, job_id: int) -> JobReport:
    """A job with, for an optimisation, its summary per fixed point and (on the paper's grid) the
    comparison with the paper's table."""
    from workers.jobspec import OptimiseJobSpec
    from workers.reference_data import PAPER_SECONDS
    from workers.reference_data.compare import compare_with_paper, is_paper_grid

    job = require_job(ctx, job_id)
    view = JobView.model_validate(job).model_dump()
    if job.kind != JobKind.OPTIMISE:
        return JobReport(**view)
    summary = ctx.store.samples.job_summary(job_id=job_id)
    comparison = None
    if summary and job.robot_id == PAPER_ROBOT_ID and is_paper_grid(OptimiseJobSpec.from_dict(job.parameters)):
        comparison = compare_with_paper(ctx.store.samples.export(job_id=job_id))
    per_fp = (comparison or {}).get("per_fixed_point", {})
    paper_of = lambda s: {k: per_fp.get((s.xdot, s.y), {}).get(k) for k in ("paper_feasible", "paper_mean_mcot")}
    fps = [FixedPointReport.model_validate(s).model_copy(update=paper_of(s)) for s in summary]
    paper = None
    if comparison:
        paper = PaperComparison(paper_seconds=PAPER_SECONDS, **{k: comparison[k] for k in PaperComparison.model_fields
                                                                 if k != "paper_seconds"})
    return JobReport(**view, fixed_points=fps, paper=paper, solve_time=sum(s.solve_time for s in summary))

__all__ = ["DEFAULT_CHUNK_SIZE", "DEFAULT_MAX_FORCE", "DEFAULT_THETA_BOUNDS", "MAX_FIXED_POINTS", "Deleted",
           "FixedGrid", "FixedPointReport", "JobAccepted", "JobReport", "JobView", "JobsPage", "JobsQuery",
           "FunnelsJobRequest", "OptimiseJobRequest", "PaperComparison", "TrainJobRequest", "build_spec", "cancel_job", "check_job_size",
           "delete_job",
           "job_report", "list_jobs", "prepare_resume", "require_job",
           "submit_funnels", "submit_optimise", "submit_train"]
