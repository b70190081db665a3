"""The processes a runner's job drivers run in: one Ray actor per running job, and one spare started
ahead of time with the drivers' modules imported.

A job's driver used to be a Ray task (num_cpus=0). Its worker process is over Ray's pool of idle
workers (one per CPU, which the solves keep), so Ray often ended it after a job and started a fresh one
for the next: that job then waited for the imports (3.0-3.6 s on the Xeon host of
docs/results/handoff.md) before its first solve. A spare actor pays them while the runner waits: it is
started when no job runs (at the runner's start, when its last job ends), never beside a running job,
whose solves need the cores (a spare started as a job was handed took 1.7-2.2 s of CPU from it on 2
cores). A job handed while another runs starts an actor of its own.

One job per actor: stopping a job by force is killing its actor, as a task's forced cancel ended
its worker; its solves are cancelled first (recursively), and a killed owner's leased workers are
released by Ray. An actor whose node dies is restarted once and its job retried once, as the task was
(max_retries=1); the job resumes from its stored rows.
"""

from __future__ import annotations

import logging

log = logging.getLogger("hopper.jobs")


class DriverHost:
    """A Ray actor (num_cpus=0: a driver waits on its solves) that runs one stored job's driver."""

    def __init__(self, database_url: str | None = None, db_retry_seconds: float = 30.0):
        # what every job's driver imports first, so that the job handed to this actor does not wait for it
        import service.runner.drivers  # noqa: F401
        import workers.fanout  # noqa: F401

        # and its store, connected (the database's driver imported, a connection in the pool): 0.12 s of CPU
        # of a job's start on a quiet core, 0.3-0.8 s in this niced process at a load of 5 (2 cores)
        self._store, self._opened = None, (database_url, db_retry_seconds)
        if database_url is not None:
            from db.store import Store

            try:
                store = Store(database_url, retry_seconds=db_retry_seconds)
                with store.engine.connect() as conn:
                    conn.exec_driver_sql("SELECT 1")
                self._store = store
            except Exception:  # the job opens its own, and says what is wrong
                log.warning("a driver's store could not be opened ahead", exc_info=True)

    def ready(self) -> bool:
        return True

    def run(self, database_url: str, job_id: int, db_retry_seconds: float) -> str:
        from service.runner.drivers import run_stored_job_task

        store, self._store = self._store, None  # one job per actor
        if store is not None and self._opened != (database_url, db_retry_seconds):  # (another store: not this one)
            store.close()
            store = None
        return run_stored_job_task(database_url, job_id, db_retry_seconds, store=store)


class DriverHosts:
    """Hands jobs to driver actors (remote: the job's ref), keeps one spare ready, stops a job by force
    (stop) and ends a finished job's actor (release)."""

    def __init__(self, ray, database_url: str | None = None, db_retry_seconds: float = 30.0):
        self._ray = ray
        self._cls = ray.remote(num_cpus=0, max_restarts=1, max_task_retries=1)(DriverHost)
        self._store_args = (database_url, db_retry_seconds)  # the store each actor opens ahead of its job
        self._spare = None
        self._hosts: dict = {}  # a running job's ref -> its actor

    def warm(self) -> None:
        """Start the spare (its imports run in its own process; this returns at once)."""
        if self._spare is None:
            self._spare = self._cls.remote(*self._store_args)

    def remote(self, database_url: str, job_id: int, db_retry_seconds: float):
        actor, self._spare = self._spare or self._cls.remote(*self._store_args), None
        ref = actor.run.remote(database_url, job_id, db_retry_seconds)
        self._hosts[ref] = actor  # the next job's spare is started once this one ends (_ended)
        return ref

    def _ended(self) -> None:
        """A job's actor went: with none left running, the next job's spare starts now (the cores are free)."""
        if not self._hosts:
            self.warm()

    def stop(self, ref) -> None:
        """Stop a running job by force: its solves, then its driver's process."""
        actor = self._hosts.pop(ref, None)
        try:
            self._ray.cancel(ref, force=False, recursive=True)
        except Exception:  # already finished: nothing to cancel
            log.debug("cancel of a finished job's task", exc_info=True)
        if actor is not None:
            self._ray.kill(actor, no_restart=True)
        self._ended()

    def release(self, ref) -> None:
        """The job's driver returned (or died): its actor goes (a clean process for every job)."""
        self._kill(ref)
        self._ended()

    def _kill(self, ref) -> None:
        actor = self._hosts.pop(ref, None)
        if actor is not None:
            self._ray.kill(actor, no_restart=True)

    def close(self) -> None:
        for ref in list(self._hosts):
            self._kill(ref)
        if self._spare is not None:
            self._ray.kill(self._spare, no_restart=True)
            self._spare = None
