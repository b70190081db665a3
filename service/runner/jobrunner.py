"""Runs the jobs recorded in the store in the background, from a long-lived process (the API),
on Ray, without blocking it.

A job is queued by a submission; this thread claims it and runs its driver in a Ray actor of its own
(driver_hosts.py: a spare one waits with the imports done). A cancelled job's driver stops itself; one
that does not is stopped by force (its solves cancelled, its actor killed). A job
survives a restart of the process: on a clean shutdown the jobs it had submitted go back to
`queued`, and a `running` job whose progress stopped for stale_job_seconds (its driver died)
is taken over and resumed. Every status move is a compare-and-set, so several runners (several
API processes, `hopper runner`s) against one database each run a job once.
"""

from __future__ import annotations

import logging
import threading
import time

from db.notify import QUEUED
from db.records import JobKind, JobStatus
from db.store import Store
from service.settings import Settings
from workers.jobs import INTERRUPTED, driver_name
from workers.raycluster import ensure_ray, plain_error, stop_ray

log = logging.getLogger("hopper.jobs")
#: How long a cancelled job's driver has to stop by itself before its task is killed.
CANCEL_GRACE_SECONDS = 10.0
#: How often a runner writes its heartbeat row (it polls for jobs every HOPPER_JOB_POLL_SECONDS).
BEAT_SECONDS = 1.0


class JobRunner:
    def __init__(self, store: Store, settings: Settings):
        self.store = store
        self.settings = settings
        self._refs: dict[int, object] = {}
        self._cancelled_at: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="hopper-job-runner", daemon=True)
        self._started_ray = False
        self._hosts = None
        self._warm = False
        self._torn_down = False
        self.name = f"runner {driver_name()}"

    def start(self, *, warm: bool = False) -> None:
        """Start taking jobs. warm: start (or join) the Ray cluster now, not at the first job, so that the
        first job handed over (`hopper optimise` with a runner up) finds it running."""
        self._warm = warm
        self._thread.start()

    def _ray(self):
        import ray

        if not ray.is_initialized():
            self._started_ray = ensure_ray(self.settings.ray_address, self.settings.ray_num_cpus)
        if self._hosts is None:
            from service.runner.driver_hosts import DriverHosts

            self._hosts = DriverHosts(ray, self.settings.database_url, self.settings.db_retry_seconds)
            self._hosts.warm()
        return ray

    def _loop(self) -> None:
        if self._warm:
            try:
                self._ray()
            except Exception:  # the first job tries again, and its row says why
                log.exception("job runner could not start Ray")
        # Postgres: a queued job wakes the loop at once (NOTIFY, db/notify.py); the poll's period stays, for what
        # no notification says (a job to take over, a job of its own finished) and on SQLite
        queued = self.store.listen(QUEUED) if self.settings.listen_for_jobs else None
        try:
            self._serve(queued)
        finally:
            if queued is not None:
                queued.close()
        self._teardown()  # here, in the thread that started Ray (see shutdown)

    def _serve(self, queued) -> None:
        beat_at = float("-inf")
        while not self._stop.is_set():
            try:
                # a beat a second at most (a write): `hopper optimise` hands its job over only to a runner
                # that beat lately; the polls between are reads, so a handed job waits a quarter second
                if time.monotonic() - beat_at >= BEAT_SECONDS:
                    self.store.runners.beat(self.name)
                    beat_at = time.monotonic()
                self.poll()
            except Exception:  # keep serving; the error is in the log and the job row
                log.exception("job runner poll failed")
            if queued is not None and queued.listening:
                queued.wait(self.settings.job_poll_seconds)  # (a stop is seen within the period, as before)
            else:
                self._stop.wait(self.settings.job_poll_seconds)

    def poll(self) -> None:
        active = self.store.jobs.list(status=(JobStatus.QUEUED, JobStatus.RUNNING), limit=1000)
        active_ids = {j.id for j in active}
        for job in reversed(active):
            if job.id in self._refs:
                continue
            if job.status == JobStatus.QUEUED:
                if not self.store.jobs.claim(job.id, self.name):  # of two runners, one wins
                    continue
            elif not self.store.jobs.take_over(job.id, self.name, silent_for=self.settings.stale_job_seconds):
                continue  # its driver's heartbeat is fresh (or another runner took it first)
            ray = self._ray()
            log.info("submitting job %s (%s)", job.id, job.kind.value)
            self._refs[job.id] = self._hosts.remote(self.settings.database_url, job.id, self.settings.db_retry_seconds)
        if not self._refs:
            return
        ray = self._ray()
        done, _ = ray.wait(list(self._refs.values()), num_returns=len(self._refs), timeout=0)
        for jid, ref in list(self._refs.items()):
            if ref in done:
                del self._refs[jid]
                self._hosts.release(ref)
                try:
                    ray.get(ref)
                except Exception as exc:  # the task itself died; make sure the row says so
                    self.store.jobs.finish(jid, JobStatus.FAILED, error=plain_error(exc))
            elif jid not in active_ids:
                # Cancelled (or deleted) while it ran. Its driver sees that in the job's row and stops
                # its own tasks, counting the rows as it goes; a driver that does not (a training
                # job) is stopped by force after a grace period.
                first = self._cancelled_at.setdefault(jid, time.monotonic())
                if time.monotonic() - first > CANCEL_GRACE_SECONDS:
                    log.info("stopping cancelled job %s", jid)
                    self._hosts.stop(ref)
                    self._recount(jid)
                    del self._refs[jid]
        for jid in list(self._cancelled_at):
            if jid not in self._refs:
                del self._cancelled_at[jid]

    def _recount(self, job_id: int) -> None:
        """An optimisation job stopped by force: its counters from its rows (only those jobs have rows)."""
        job = self.store.jobs.get(job_id)
        if job is not None and job.kind == JobKind.OPTIMISE:
            self.store.jobs.refresh_counts(job_id)

    def _hand_back_interrupted(self, job_id: int) -> None:
        """Cancelling the task can interrupt its driver before the job is handed back; the driver then marks
        it cancelled as if by Ctrl-C (seen once in CI: the API restart test found it cancelled, not queued).
        Such a job (this runner submitted it: it is one of its tasks) is queued again; one a user
        cancelled says so in its error and keeps its status."""
        job = self.store.jobs.get(job_id)
        if job is not None and job.status == JobStatus.CANCELLED and job.error == INTERRUPTED:
            self.store.jobs.transition(job_id, from_status=[JobStatus.CANCELLED], to_status=JobStatus.QUEUED,
                                       error=None)

    def shutdown(self) -> None:
        """Stop taking jobs, hand the running ones back to the queue and stop the Ray cluster this runner started.
        That is done by the runner's own thread as it ends: Ray starts a private cluster's processes with a
        parent-death signal, which Linux sends when the *thread* that started them ends, so a raylet started
        from this thread was SIGKILLed as the thread returned, before ray.shutdown(), and its agents were left
        behind (found by a new user's `hopper runner`)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=120)
        elif not self._torn_down:  # a runner driven by hand, poll by poll, never started its thread
            self._teardown()

    def _teardown(self) -> None:
        self._torn_down = True
        if self._thread.ident is not None:
            try:
                self.store.runners.gone(self.name)  # no more jobs handed here
            except Exception:  # its beat goes stale instead
                log.exception("job runner could not remove its row")
        if self._refs:
            import ray

            for ref in self._refs.values():
                self._hosts.stop(ref)
            ray.wait(list(self._refs.values()), num_returns=len(self._refs), timeout=10)
            for jid in self._refs:
                if not self.store.jobs.transition(jid, from_status=[JobStatus.RUNNING], to_status=JobStatus.QUEUED,
                                                 error=None):  # resumed by the next process
                    self._hand_back_interrupted(jid)
                self._recount(jid)
            self._refs.clear()
        if self._hosts is not None:
            self._hosts.close()
        if self._started_ray:
            stop_ray()
