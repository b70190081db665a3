"""Which driver runs a job of each kind: the one mapping from JobKind to its driver, and the ways a job
is run to its end (a runner's Ray task; the CLI, here).

Every driver is a workers.jobs.JobDriver (one skeleton: start by compare-and-set, heartbeat, cancel,
interrupt, failure, finish); those of optimisation, training and funnels jobs live in workers/, the
execute job's here (execute.py: it rolls plans out, the planning layer, which workers cannot import).
A kind without a driver is an error that fails the job with a message naming the kinds, never another
kind's run. The solver and the training code are imported only when a job of their kind runs. What
follows a job of a kind is a runner rule (chaining.py), applied here.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial
from typing import Any, Callable

from db.records import JobKind, JobStatus
from db.store import Store
from service.usecases.context import Context
from service.usecases.errors import Conflict, WorkFailed, translate
from service.usecases.jobs import require_job
from workers.jobs import JobCancelled, JobDriver, JobFailed


@dataclass(frozen=True)
class RunOptions:
    """How a driver reports and where its Ray tasks go (each kind takes what it uses)."""

    on_progress: Callable | None = None
    ray_address: str | None = None
    num_cpus: int | None = None
    log: Callable[[str], None] = lambda msg: None
    in_ray_task: bool = False  # the driver runs in a Ray task (a runner's): it may fan its work out from there


class UnknownJobKind(ValueError):
    """A stored job whose kind no driver runs."""


def _optimise(store: Store, job_id: int, o: RunOptions) -> JobDriver:
    from workers.fanout import OptimiseDriver

    return OptimiseDriver(store, job_id, on_progress=o.on_progress, ray_address=o.ray_address, num_cpus=o.num_cpus)


def _funnels(store: Store, job_id: int, o: RunOptions) -> JobDriver:
    from workers.funnels_job import FunnelsDriver

    return FunnelsDriver(store, job_id, on_progress=o.on_progress, ray_address=o.ray_address, num_cpus=o.num_cpus)


def _train(store: Store, job_id: int, o: RunOptions) -> JobDriver:
    from workers.train import TrainDriver

    return TrainDriver(store, job_id, log=o.log)


def _execute(store: Store, job_id: int, o: RunOptions) -> JobDriver:
    from service.runner.execute import ExecuteDriver

    return ExecuteDriver(store, job_id, fan_out=o.in_ray_task)


#: kind -> the driver of job_id (store, job_id, options); each driver decodes its own job's parameters.
DRIVERS: dict[JobKind, Callable[[Store, int, RunOptions], JobDriver]] = {
    JobKind.OPTIMISE: _optimise,
    JobKind.TRAIN: _train,
    JobKind.FUNNELS: _funnels,
    JobKind.EXECUTE: _execute,
}
assert set(DRIVERS) == set(JobKind), "every job kind has its driver"


def run_stored_job(store: Store, job_id: int, options: RunOptions = RunOptions()) -> Any:
    """Run job `job_id` to its end with its kind's driver, and its kind's chaining rule; returns the
    driver's outcome (OptimiseOutcome, TrainOutcome, FunnelsOutcome; None for an execute job).
    UnknownJobKind (the job failed with the same message) when no driver runs its kind."""
    from service.runner.chaining import RULES

    job = store.jobs.require(job_id)
    make = DRIVERS.get(job.kind)
    if make is None:
        message = (f"job {job_id} is a {job.kind.value} job, which no driver here runs "
                   f"(drivers: {', '.join(k.value for k in DRIVERS)})")
        store.jobs.transition(job_id, from_status=[JobStatus.QUEUED, JobStatus.RUNNING], to_status=JobStatus.FAILED,
                              error=message)
        raise UnknownJobKind(message)
    rule = RULES.get(job.kind)
    return make(store, job_id, options).run(then=None if rule is None else partial(rule, log=options.log))


def run_stored_job_task(database_url: str, job_id: int, db_retry_seconds: float = 30.0, *,
                        store: Store | None = None) -> str:
    """What a runner hands to Ray (jobrunner.py): run the stored job in a Ray worker; returns its status.
    store: that database's store, opened ahead (driver_hosts.py; closed here as one opened here is)."""
    store = store if store is not None else Store(database_url, retry_seconds=db_retry_seconds)
    try:
        try:
            run_stored_job(store, job_id, RunOptions(in_ray_task=True))
        except Exception:
            pass  # the job's row holds the error; the runner reads the status
        return store.jobs.require(job_id).status.value
    finally:
        store.close()


def run_job(ctx: Context, job_id: int, *, on_progress: Callable | None = None, log=lambda msg: None) -> Any:
    """Run a stored job here, to its end (the CLI's way; a runner hands it to Ray instead).

    Returns the kind's outcome; WorkFailed when the job failed (its row says why), Conflict
    when it was cancelled meanwhile. KeyboardInterrupt marks it cancelled and propagates."""
    require_job(ctx, job_id)
    try:
        return run_stored_job(ctx.store, job_id, RunOptions(on_progress=on_progress, ray_address=ctx.settings.ray_address,
                                                            num_cpus=ctx.settings.ray_num_cpus, log=log))
    except JobCancelled as exc:
        raise Conflict(str(exc)) from None
    except (JobFailed, UnknownJobKind) as exc:
        raise WorkFailed(f"job {job_id} failed: {exc}") from None
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        known = translate(exc)
        if known is None:
            raise
        raise WorkFailed(f"job {job_id} failed: {known}") from None
