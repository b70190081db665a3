"""Wake-ups between processes of one store (db/notify.py): on Postgres a job's writes NOTIFY, on commit, those who
LISTEN (a runner: a queued job; `hopper optimise`: its job's changes); on SQLite a listener's wait is a sleep."""

import time

from db.notify import CHANGED, QUEUED
from db.records import JobKind, JobStatus
from db.store import Store


def test_a_queued_job_and_its_changes_wake_listeners_on_postgres(store, db_url):
    other = Store(db_url)  # another process's store: its own connections
    queued, changed = store.listen(QUEUED), store.listen(CHANGED)
    try:
        postgres = store.dialect == "postgresql"
        assert queued.listening == changed.listening == postgres
        t0 = time.monotonic()
        assert not queued.wait(0.2)  # nothing yet: the whole timeout
        assert time.monotonic() - t0 >= 0.19
        job = other.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=4)
        assert queued.wait(5) == postgres
        assert other.jobs.claim(job.id, runner="r")
        assert changed.wait(5, payload=job.id) == postgres
        assert not changed.wait(0.2, payload=job.id + 1)  # another job's change does not wake this follower
        other.jobs.update(job.id, n_done=2)
        assert changed.wait(5, payload=job.id) == postgres
        assert other.jobs.finish(job.id, JobStatus.COMPLETED)
        assert changed.wait(5, payload=job.id) == postgres
        assert not queued.wait(0.1)  # claims and progress do not say "queued"
        assert other.jobs.transition(job.id, from_status=[JobStatus.COMPLETED], to_status=JobStatus.QUEUED)
        assert queued.wait(5) == postgres
        running = other.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=1, status=JobStatus.RUNNING)
        assert not queued.wait(0.2) and running.status == JobStatus.RUNNING  # held by its creator: not for runners
    finally:
        queued.close()
        changed.close()
        other.close()
