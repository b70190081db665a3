"""Which driver runs a job of each kind: the one mapping from JobKind to its driver.

The drivers of optimisation, training and funnels jobs live in workers/, the execute job's in the
use cases (it rolls plans out: the planning layer, which workers cannot import); this mapping, above
both, is the only place a kind is dispatched. A kind without a driver is an error that fails the job
with a message, never another kind's run. The solver and the training code are imported only when
a job of their kind runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from db.records import JobKind, JobStatus
from db.store import Store
from workers.jobs import heartbeat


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


def _optimise(store: Store, job_id: int, o: RunOptions):
    from workers.fanout import run_optimise_job

    return run_optimise_job(store, job_id, on_progress=o.on_progress, ray_address=o.ray_address, num_cpus=o.num_cpus)


def _funnels(store: Store, job_id: int, o: RunOptions):
    from workers.funnels import run_funnels_job

    return run_funnels_job(store, job_id, on_progress=o.on_progress, ray_address=o.ray_address, num_cpus=o.num_cpus)


def _train(store: Store, job_id: int, o: RunOptions):
    from workers.train import run_train_job

    return run_train_job(store, job_id, log=o.log)


def _execute(store: Store, job_id: int, o: RunOptions):
    from service.usecases.executions import run_execution_job

    return run_execution_job(store, job_id, fan_out=o.in_ray_task)


#: kind -> driver(store, job_id, options); each driver decodes its own job's parameters (its spec).
DRIVERS: dict[JobKind, Callable[[Store, int, RunOptions], Any]] = {
    JobKind.OPTIMISE: _optimise,
    JobKind.TRAIN: _train,
    JobKind.FUNNELS: _funnels,
    JobKind.EXECUTE: _execute,
}
assert set(DRIVERS) == set(JobKind), "every job kind has its driver"


def run_stored_job(store: Store, job_id: int, options: RunOptions = RunOptions()):
    """Run job `job_id` to its end with its kind's driver, its heartbeat beating meanwhile; returns the
    driver's outcome (OptimiseOutcome, TrainOutcome, FunnelsOutcome; None for an execute job).
    UnknownJobKind (the job failed with the same message) when no driver runs its kind."""
    job = store.jobs.require(job_id)
    driver = DRIVERS.get(job.kind)
    if driver is None:
        message = (f"job {job_id} is a {job.kind.value} job, which no driver here runs "
                   f"(drivers: {', '.join(k.value for k in DRIVERS)})")
        store.jobs.transition(job_id, from_status=[JobStatus.QUEUED, JobStatus.RUNNING], to_status=JobStatus.FAILED,
                              error=message)
        raise UnknownJobKind(message)
    with heartbeat(store, job_id):
        return driver(store, job_id, options)
