"""`hopper optimise` with a runner up (issue 33), a real `hopper runner` process on SQLite and on Postgres: the
job is handed to it and followed from the store, the command says so, and the rows are those of the same job
run here; with the runner stopped the command runs the job here again; Ctrl-C cancels a handed-over job."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from db.records import SOLVED_COLUMNS, JobStatus
from db.store import Store
from tests.helpers import ChunkHold, assert_store_checks, wait_until

HOPPER = os.path.join(os.path.dirname(sys.executable), "hopper")
ARGS = ["optimise", "--fixed-point", "3,1.5", "--fixed-point", "4,1.4", "--grid", "3x4"]
TABLE_COLUMNS = [c for c in SOLVED_COLUMNS if c != "solve_time"]


def _runner(db_url: str, ray_cluster: str) -> subprocess.Popen:
    return subprocess.Popen([HOPPER, "runner", "--db", db_url, "--ray-address", ray_cluster], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "HOPPER_JOB_POLL_SECONDS": "0.2"})


def _up(store, runner) -> str:
    def alive():
        assert runner.poll() is None, runner.communicate()[1][-2000:]
        return store.runners.alive(within=10)

    return wait_until(alive, "the runner's first beat", timeout=180, every=0.2)[0].name


def _stop(runner) -> str:
    if runner.poll() is None:
        runner.send_signal(signal.SIGTERM)
    return runner.communicate(timeout=60)[1]


def _optimise(db_url: str, *extra: str) -> tuple[dict, str]:
    proc = subprocess.run([HOPPER, *ARGS, "--db", db_url, "--json", *extra], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout), proc.stderr


def _table(store, job_id: int) -> list[tuple]:
    return sorted((r.fixed_xdot, r.fixed_y, *(getattr(r, c) for c in TABLE_COLUMNS))
                  for r in store.samples.page(job_id=job_id, limit=10_000))


@pytest.mark.slow
def test_a_job_handed_to_a_runner_gives_the_rows_of_a_job_run_here(store, db_url, ray_cluster):
    runner = _runner(db_url, ray_cluster)
    try:
        name = _up(store, runner)
        handed, err = _optimise(db_url)
        assert f"handed to {name}" in err and handed["ran"] == f"handed to {name}", err
        here, err = _optimise(db_url, "--here", "--ray-address", ray_cluster)
        assert "running here on the Ray cluster at" in err and handed["ran"] != here["ran"], err
    finally:
        log = _stop(runner)
    assert f"submitting job {handed['job_id']}" in log and f"submitting job {here['job_id']}" not in log, log
    a, b = (store.jobs.get(j) for j in (handed["job_id"], here["job_id"]))
    assert a.status == b.status == JobStatus.COMPLETED
    assert a.result["stored_cycles"] == 0 and b.result["stored_cycles"] == 2  # the second read the first's cycles
    assert len(_table(store, a.id)) == 24 and _table(store, a.id) == _table(store, b.id)  # digit for digit
    strip = [{k: v for k, v in fp.items() if k != "solve_time"} for fp in handed["fixed_points"]]
    assert strip == [{k: v for k, v in fp.items() if k != "solve_time"} for fp in here["fixed_points"]]
    assert store.runners.alive(within=3600) == []  # a stopped runner removes its row: nothing is handed to it
    alone, err = _optimise(db_url)
    assert alone["ran"] == "ran here on a private Ray cluster" and "running here on a private Ray cluster" in err
    assert _table(store, alone["job_id"]) == _table(store, a.id)
    assert_store_checks(store)


@pytest.mark.slow
def test_ctrl_c_cancels_a_job_a_runner_drives(tmp_path, ray_cluster):
    db_url = f"sqlite:///{tmp_path / 'hopper.db'}"
    store = Store(db_url)
    store.migrate()
    runner = _runner(db_url, ray_cluster)
    try:
        _up(store, runner)
        with ChunkHold((4.0, 1.4)):  # the job cannot complete before the Ctrl-C
            proc = subprocess.Popen([HOPPER, *ARGS, "--db", db_url], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True)
            wait_until(lambda: store.samples.count() >= 12 or proc.poll() is not None, "the first rows", timeout=240)
            assert proc.poll() is None, proc.communicate()[1][-2000:]
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=60)
            job = store.jobs.list(limit=1)[0]
            assert proc.returncode == 130 and f"hopper optimise --resume {job.id}" in err, err
            assert job.status == JobStatus.CANCELLED
            # its driver sees the cancel in the row and stops with its rows counted; the runner lives on
            wait_until(lambda: store.jobs.get(job.id).n_done == store.samples.count(job_id=job.id) >= 12,
                       "the cancelled job's count of its rows", timeout=120)
            assert runner.poll() is None and store.samples.count(job_id=job.id) < job.n_total
    finally:
        _stop(runner)
        store.close()
