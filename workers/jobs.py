"""One entry point that runs a job recorded in the store, whatever its kind.

The service hands it to Ray (`run_job.remote(db_url, job_id)`); it never imports the solver
or the training code itself. Running a job twice is safe: optimisation rows are upserted
and stored rows are skipped.
"""

from __future__ import annotations

from db.store import Store


def run_job(db_url: str, job_id: int, checkpoint_dir: str = "checkpoints") -> str:
    store = Store(db_url)
    try:
        job = store.require_job(job_id)
        if job["kind"] == "optimise":
            from workers.fanout import run_optimise_job

            run_optimise_job(store, job_id)
        elif job["kind"] == "train":
            from workers.train import run_train_job

            run_train_job(store, job_id, checkpoint_dir=checkpoint_dir)
        else:
            store.update_job(job_id, status="failed", error=f"unknown job kind {job['kind']!r}")
        return store.require_job(job_id)["status"]
    finally:
        store.close()
