"""Run any job recorded in the store, whatever its kind: the one entry point below the use cases.

Running a job twice is safe: optimisation rows are upserted and stored rows are skipped. While a
job runs here, a heartbeat goes into its row every HEARTBEAT_SECONDS (apart from its progress: a
long training epoch stores no rows), so a runner elsewhere can tell a silent driver from a slow one.
The solver and the training code are imported only when a job of their kind runs.
"""

from __future__ import annotations

import os
import socket
import threading
from contextlib import contextmanager

from db.records import JobKind
from db.store import Store

#: The error of a job whose driver was interrupted (Ctrl-C, or its Ray task cancelled by a runner that is
#: stopping): the runner that stops hands such a job back (service.usecases.jobrunner).
INTERRUPTED = "interrupted (Ctrl-C); resume with --resume"

#: How often a driver says its job is alive. A runner takes a job over after HOPPER_STALE_JOB_SECONDS
#: of silence (30 by default: fifteen missed beats).
HEARTBEAT_SECONDS = 2.0


def driver_name() -> str:
    return f"{socket.gethostname()}/{os.getpid()}"


@contextmanager
def heartbeat(store: Store, job_id: int, interval: float = HEARTBEAT_SECONDS):
    """Write the job's heartbeat every `interval` seconds while the block runs (a thread of its own)."""
    stop = threading.Event()
    name = driver_name()

    def beat() -> None:
        while not stop.wait(interval):
            try:
                store.jobs.heartbeat(job_id, name)
            except Exception:  # a lost connection: the next beat tries again; the job's own writes retry
                pass

    thread = threading.Thread(target=beat, name=f"heartbeat-job-{job_id}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=interval + 5)


def run_stored_job(store: Store, job_id: int, *, on_progress=None, ray_address: str | None = None,
                   num_cpus: int | None = None, log=lambda msg: None):
    """Run job `job_id` to its end; returns the kind's outcome (OptimiseOutcome, TrainOutcome, FunnelsOutcome)."""
    job = store.jobs.require(job_id)
    with heartbeat(store, job_id):
        if job.kind == JobKind.OPTIMISE:
            from workers.fanout import run_optimise_job

            return run_optimise_job(store, job_id, on_progress=on_progress, ray_address=ray_address,
                                    num_cpus=num_cpus)
        if job.kind == JobKind.FUNNELS:
            from workers.funnels import run_funnels_job

            return run_funnels_job(store, job_id, on_progress=on_progress, ray_address=ray_address, num_cpus=num_cpus)
        from workers.train import run_train_job

        return run_train_job(store, job_id, log=log)
