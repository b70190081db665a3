"""What every job driver shares: its name, its heartbeat, the error of an interrupted job.

Running a job twice is safe: optimisation rows are upserted and stored rows are skipped. While a
job runs, a heartbeat goes into its row every HEARTBEAT_SECONDS (apart from its progress: a long
training epoch stores no rows), so a runner elsewhere can tell a silent driver from a slow one.
Which driver runs which kind: service.usecases.job_drivers.
"""

from __future__ import annotations

import os
import socket
import threading
from contextlib import contextmanager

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
