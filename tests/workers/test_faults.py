"""Faults during the main job, each ending with `hopper db check`: the Postgres server restarted
mid-job (a throwaway cluster, so the shared server is not touched). The SIGKILLed driver and Ray
worker are in test_fanout.py."""

import threading

import pytest

from db.records import JobKind, JobStatus
from db.store import Store
from tests.helpers import LONG_JOB, ChunkHold, assert_store_checks, wait_until
from tests.pgcluster import ThrowawayPostgres
from workers.fanout import run_optimise_job
from workers.jobspec import OptimiseJobSpec

#: Rows written all the while the server restarts (2,400 initial conditions, about 2 ms each on two
#: workers): the driver must lose its connection mid-write, so only its last fixed point is held (the
#: other 1,800 rows are written through the restart; the job cannot end before it on any machine).
BIG = dict(LONG_JOB, sampler={"kind": "grid", "levels": 10, "angles": 60})


@pytest.mark.slow
def test_a_postgres_restart_mid_job_loses_and_duplicates_nothing(ray_cluster):
    with ThrowawayPostgres() as pg:
        url = pg.url()
        store = Store(url, retry_seconds=60)
        store.migrate()
        spec = OptimiseJobSpec(**BIG)
        job = store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total).id
        errors = []
        watcher = Store(url, retry_seconds=60)
        with ChunkHold(BIG["fixed_points"][-1]):
            driver = threading.Thread(target=lambda: _run(store, job, errors))
            driver.start()
            wait_until(lambda: watcher.samples.count(job_id=job) >= 40 or not driver.is_alive(), "40 rows stored",
                       timeout=120, every=0.1)
            before = watcher.samples.count(job_id=job)
            assert 40 <= before < spec.n_total, errors  # (its last point held: the job cannot have ended)
            pg.restart()  # every connection is cut; the server is down for a moment
        driver.join(timeout=180)
        assert not driver.is_alive() and not errors, errors
        j = watcher.jobs.get(job)
        assert j.status == JobStatus.COMPLETED and j.n_done == spec.n_total
        rows = watcher.samples.page(job_id=job, limit=10_000)
        keys = {(r.fixed_point_id, r.ic_index) for r in rows}
        assert len(rows) == len(keys) == spec.n_total  # none lost, none twice
        assert store.retries > 0  # the driver did lose its connection, and retried
        assert_store_checks(watcher)
        watcher.close()
        store.close()


def _run(store, job, errors):
    try:
        run_optimise_job(store, job)
    except Exception as exc:  # reported by the test
        errors.append(repr(exc))
