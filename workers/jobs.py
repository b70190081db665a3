"""Run any job recorded in the store, whatever its kind: the one entry point below the use cases.

Running a job twice is safe: optimisation rows are upserted and stored rows are skipped.
The solver and the training code are imported only when a job of their kind runs.
"""

from __future__ import annotations

from db.records import JobKind
from db.store import Store


def run_stored_job(store: Store, job_id: int, *, on_progress=None, ray_address: str | None = None,
                   num_cpus: int | None = None, log=lambda msg: None):
    """Run job `job_id` to its end; returns the kind's outcome (OptimiseOutcome or TrainOutcome)."""
    job = store.jobs.require(job_id)
    if job.kind == JobKind.OPTIMISE:
        from workers.fanout import run_optimise_job

        return run_optimise_job(store, job_id, on_progress=on_progress, ray_address=ray_address, num_cpus=num_cpus)
    from workers.train import run_train_job

    return run_train_job(store, job_id, log=log)
