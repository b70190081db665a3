"""One job driver skeleton: what every driver of every kind does around its own work.

A driver (optimisation, training, funnels, execution) is a JobDriver with its hooks: `decode` the job's
parameters, `start_fields` written as it starts, `work` (the kind's own computation, which checks
`cancelled()` between its results), and, where it has Ray tasks of its own, `stop`, `recount` and `close`
(RayDriver: its tasks cancelled and its own cluster shut down, as a fan-out's are).
`JobDriver.run` is the rest, written once (OMPL's Planner: the loop once, a hook per planner): require
the job, check its kind, start it by compare-and-set or raise, beat its heartbeat, then the ladder:

- KeyboardInterrupt (Ctrl-C, or the driver's Ray task cancelled by a runner that is stopping): its tasks
  stopped, its counters recounted, the job cancelled with `interrupted` as its error; re-raised;
- JobCancelled (seen in the job's row): its tasks stopped, counters recounted; re-raised, status kept;
- Ray's TaskCancelledError (its tasks cancelled from outside): counters recounted; re-raised, whoever
  cancelled them decides the status;
- any other exception: the job failed with its message; its tasks stopped; re-raised;

and, after `close` (its own Ray cluster shut down), completed by compare-and-set: JobCancelled when it
was cancelled after its last result. Running a job twice is safe: each kind's writes are upserts keyed by
the job. While a job runs, a heartbeat goes into its row every HEARTBEAT_SECONDS (apart from its
progress: a long training epoch stores no rows), so a runner elsewhere can tell a silent driver from a
slow one. Which driver runs which kind: the runner's registry (service.runner.drivers).
"""

from __future__ import annotations

import os
import socket
import sys
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

from db.records import JobKind, JobRecord, JobStatus
from db.store import Store
from workers.raycluster import ensure_ray, plain_error, stop_ray

#: The error of a job whose driver was interrupted (Ctrl-C, or its Ray task cancelled by a runner that is
#: stopping): the runner that stops hands such a job back (service.runner.jobrunner).
INTERRUPTED = "interrupted (Ctrl-C); resume with --resume"

#: How often a driver says its job is alive. A runner takes a job over after HOPPER_STALE_JOB_SECONDS
#: of silence (30 by default: fifteen missed beats).
HEARTBEAT_SECONDS = 2.0


class JobFailed(RuntimeError):
    """The job cannot complete (no limit cycle, a broken task); the job row says why."""


class JobCancelled(RuntimeError):
    """The job was cancelled while it ran (or before it started); its rows are kept and it can be resumed."""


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


@dataclass(frozen=True)
class Progress:
    """A running job's progress, as its driver reports it to a caller (the CLI's bar)."""

    n_total: int
    n_done: int
    n_infeasible: int
    elapsed: float


@dataclass(frozen=True)
class Done:
    """What a driver's work ends with: the outcome its caller gets, and what the job completes with."""

    outcome: Any
    result: dict
    fields: dict = field(default_factory=dict)  # further columns of the completed row (n_total, n_done)


#: What a runner does with a job's finished work before the job completes (its chaining rules): the
#: Done the job completes with (service.runner.chaining).
Then = Callable[["JobDriver", Done], Done]


def _task_cancelled(exc: BaseException) -> bool:
    """A Ray task cancelled from outside (Ray not loaded: no task of this process's was)."""
    rex = sys.modules.get("ray.exceptions")
    return rex is not None and isinstance(exc, rex.TaskCancelledError)


class JobDriver:
    """The skeleton (module docstring); a kind's driver sets its class attributes and writes its hooks."""

    kind: ClassVar[JobKind]
    noun: ClassVar[str]  # "an optimisation": the wrong kind's error names it
    #: the error of a job Ctrl-C stopped (INTERRUPTED: the runner that stops hands the job back)
    interrupted: ClassVar[str] = INTERRUPTED
    #: what stays of a job cancelled after its last result (said in JobCancelled)
    kept: ClassVar[str] = "its rows are kept"

    def __init__(self, store: Store, job_id: int):
        self.store = store
        self.job_id = job_id
        self.job: JobRecord | None = None
        self.spec: Any = None

    # ------------------------------------------------------------------ hooks
    def decode(self, job: JobRecord) -> Any:
        """The job's typed spec from its stored parameters."""
        return job.parameters

    def start_fields(self) -> dict:
        """Columns written as the job starts (its n_total)."""
        return {}

    def work(self) -> Done:
        raise NotImplementedError

    def stop(self) -> None:
        """Stop the driver's own Ray tasks (it was interrupted, cancelled or failed)."""

    def recount(self) -> None:
        """The job's counters from its stored rows (it stopped before its end)."""

    def close(self) -> None:
        """Release what `work` took (a Ray cluster of its own), whatever happened."""

    def complete(self, done: Done) -> bool:
        """Complete the job with its work's result; False when it is no longer running (cancelled meanwhile)."""
        return self.store.jobs.finish(self.job_id, JobStatus.COMPLETED, result=done.result, **done.fields)

    # ------------------------------------------------------------------ for the hooks
    def cancelled(self) -> bool:
        """The job was cancelled (or deleted) since it started: its row says so."""
        current = self.store.jobs.get(self.job_id)
        return current is None or current.status == JobStatus.CANCELLED

    # ------------------------------------------------------------------ the skeleton
    def run(self, then: Then | None = None) -> Any:
        """Run (or resume) the job to its end (module docstring); returns its outcome. `then`: the runner's
        rule for a finished job of this kind, applied before it completes."""
        job = self.store.jobs.require(self.job_id)
        if job.kind != self.kind:
            raise JobFailed(f"job {self.job_id} is a {job.kind.value} job, not {self.noun}")
        self.job = job
        try:
            self.spec = self.decode(job)
        except Exception as exc:  # parameters no driver can read: said in the job, not retried forever
            message = f"job {self.job_id}'s parameters do not read: {plain_error(exc)}"
            self.store.jobs.transition(self.job_id, from_status=[JobStatus.QUEUED, JobStatus.RUNNING],
                                       to_status=JobStatus.FAILED, error=message)
            raise JobFailed(message) from exc
        if not self.store.jobs.start(self.job_id, **self.start_fields()):
            raise JobCancelled(f"job {self.job_id} is {self.store.jobs.require(self.job_id).status.value}: "
                               "it was not started")
        with heartbeat(self.store, self.job_id):
            try:
                done = self.work()
                if then is not None:
                    done = then(self, done)
            except KeyboardInterrupt:
                self.stop()
                self.recount()
                self.store.jobs.finish(self.job_id, JobStatus.CANCELLED, error=self.interrupted)
                raise
            except JobCancelled:
                self.stop()
                self.recount()
                raise
            except Exception as exc:
                if _task_cancelled(exc):
                    self.recount()
                    raise
                self.store.jobs.finish(self.job_id, JobStatus.FAILED,
                                       error=str(exc) if isinstance(exc, JobFailed) else plain_error(exc))
                self.stop()
                raise
            finally:
                self.close()
            if not self.complete(done):
                raise JobCancelled(f"job {self.job_id} was cancelled after its last result; {self.kept}")
        return done.outcome


class RayDriver(JobDriver):
    """A driver whose work is Ray tasks of its own (`pending`), on a cluster it joins or starts (`start_ray`)."""

    def __init__(self, store: Store, job_id: int, *, ray_address: str | None = None, num_cpus: int | None = None):
        super().__init__(store, job_id)
        self.ray_address, self.num_cpus = ray_address, num_cpus
        self.started_ray = False
        self.pending: list = []

    def start_ray(self) -> None:
        self.started_ray = ensure_ray(self.ray_address, self.num_cpus)

    def stop(self) -> None:
        # On our own local cluster ray.shutdown() (close) ends every task: cancelling them first
        # races with their replies, and Ray 2.60's core worker then aborts the driver ("Tried to
        # complete task that was not pending"; seen twice in CI on Ctrl-C). A joined cluster's
        # workers outlive us, so there the tasks are cancelled.
        if self.started_ray:
            return
        import ray

        for ref in self.pending:
            ray.cancel(ref, force=True)

    def close(self) -> None:
        if self.started_ray:
            stop_ray()
