"""Hands the jobs recorded in the store to Ray, from the API process, without blocking it.

A job is queued by POST /jobs/...; this thread claims it and submits workers.jobs.run_job as a
Ray task. A job survives a restart of the API: on a clean shutdown the jobs this process had
submitted go back to `queued`, and a `running` job whose progress stopped for
stale_job_seconds (its driver died) is taken over and resumed.
"""

from __future__ import annotations

import logging
import threading
from datetime import datetime, timezone

log = logging.getLogger("hopper.jobs")


class JobRunner:
    def __init__(self, store, settings):
        self.store = store
        self.settings = settings
        self._refs: dict[int, object] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="hopper-job-runner", daemon=True)
        self._started_ray = False
        self._remote = None

    def start(self) -> None:
        self._thread.start()

    def _ray(self):
        import ray

        if not ray.is_initialized():
            from workers.fanout import ensure_ray

            ensure_ray(self.settings.ray_address, self.settings.ray_num_cpus)
            self._started_ray = True
        if self._remote is None:
            from workers.jobs import run_job

            # The driver task waits on its own sub-tasks most of the time: it takes no CPU slot.
            self._remote = ray.remote(num_cpus=0, max_retries=1)(run_job)
        return ray

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.poll()
            except Exception:  # keep serving; the error is in the log and the job row
                log.exception("job runner poll failed")
            self._stop.wait(self.settings.job_poll_seconds)

    def _stale(self, job) -> bool:
        updated = job["updated_at"]
        if updated.tzinfo is None:
            updated = updated.replace(tzinfo=timezone.utc)
        return (datetime.now(timezone.utc) - updated).total_seconds() > self.settings.stale_job_seconds

    def poll(self) -> None:
        for job in reversed(self.store.list_jobs(status=("queued", "running"), limit=1000)):
            jid = job["id"]
            if jid in self._refs:
                continue
            if job["status"] == "queued":
                if not self.store.claim_job(jid):
                    continue
            elif not self._stale(job):
                continue
            ray = self._ray()
            log.info("submitting job %s (%s)", jid, job["kind"])
            self.store.update_job(jid, status="running")
            self._refs[jid] = self._remote.remote(self.settings.database_url, jid, self.settings.checkpoint_dir)
        if self._refs:
            ray = self._ray()
            done, _ = ray.wait(list(self._refs.values()), num_returns=len(self._refs), timeout=0)
            for jid, ref in list(self._refs.items()):
                if ref in done:
                    del self._refs[jid]
                    try:
                        ray.get(ref)
                    except Exception as exc:  # the task died; make sure the row says so
                        job = self.store.get_job(jid)
                        if job and job["status"] in ("queued", "running"):
                            self.store.update_job(jid, status="failed", error=f"{exc.__class__.__name__}: {exc}"[:2000])

    def shutdown(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        if self._refs:
            import ray

            for jid, ref in self._refs.items():
                ray.cancel(ref, force=True, recursive=True)
                job = self.store.get_job(jid)
                if job and job["status"] == "running":
                    self.store.update_job(jid, status="queued", error=None)  # resumed by the next API process
            self._refs.clear()
        if self._started_ray:
            import ray

            ray.shutdown()
