"""The multi-node path: a Ray head and a second Ray node started here as `ray start --block` processes
(own ports, the head's own temp dir, no dashboard, one token), a job through `hopper optimise
--ray-address` into the real Postgres with rows from both nodes; and the second node killed mid-job,
the job still completing with every row once. Exactly the processes started are stopped afterwards."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess

import pytest

from db.records import JobKind, JobStatus
from db.store import Store
from tests.helpers import LONG_JOB, ChunkHold, assert_store_checks, wait_until
from tests.pgcluster import free_port
from tests.raynodes import BIN, ray_nodes
from workers.jobspec import OptimiseJobSpec


@pytest.fixture
def two_nodes():
    # a cluster of several nodes: Ray's normal mode (the single-machine switch of a private cluster off),
    # with a token of its own that every node and driver below is given
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "RAY_ADDRESS")}
    env.update(RAY_AUTH_MODE="token", RAY_AUTH_TOKEN=secrets.token_hex(32))
    port = free_port()
    common = ["--num-cpus", "1", "--block", "--disable-usage-stats"]
    head = ["start", "--head", "--port", str(port), "--include-dashboard=false", *common]
    with ray_nodes(env, head, [["start", *common]], port) as (address, started):
        yield address, env, started[1]


def _optimise(address, env, db_url, job_id):
    return subprocess.Popen([str(BIN / "hopper"), "optimise", "--resume", str(job_id), "--db", db_url,
                             "--ray-address", address], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _job(store, fields) -> tuple[int, OptimiseJobSpec]:
    spec = OptimiseJobSpec(**fields)
    return store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total).id, spec


@pytest.mark.slow
def test_a_job_on_two_nodes_and_one_node_killed_mid_job(two_nodes, pg_database):
    address, env, node = two_nodes
    store = Store(pg_database)
    store.migrate()
    try:
        # a job's chunks land on both nodes (one CPU each)
        job_id, spec = _job(store, dict(LONG_JOB, fixed_points=LONG_JOB["fixed_points"][:2]))
        out, err = _optimise(address, env, pg_database, job_id).communicate(timeout=600)
        assert store.jobs.get(job_id).status == JobStatus.COMPLETED, err[-2000:]
        rows = store.samples.page(job_id=job_id, limit=100_000)
        assert len({(r.fixed_point_id, r.ic_index) for r in rows}) == len(rows) == spec.n_total
        nodes = {r.worker.split("/")[1] for r in rows}
        assert len(nodes) >= 2, nodes  # rows from two distinct Ray nodes
        # the second node killed mid-job: its chunks are retried on the head, every row stored once
        job_id, spec = _job(store, LONG_JOB)
        with ChunkHold(LONG_JOB["fixed_points"][-1]):  # the job cannot complete before the node is killed
            driver = _optimise(address, env, pg_database, job_id)
            wait_until(lambda: store.samples.count(job_id=job_id) >= 40 or driver.poll() is not None,
                       f"40 rows of job {job_id}", timeout=300, every=0.2)
            os.killpg(node.pid, signal.SIGKILL)  # the node's raylet and its workers, at once
            node.wait(timeout=30)
            # the node died while the job still ran: its driver is up, the job running and not done
            assert driver.poll() is None, driver.communicate()[1][-2000:]
            mid = store.jobs.get(job_id)
            assert mid.status == JobStatus.RUNNING and store.samples.count(job_id=job_id) < spec.n_total
        out, err = driver.communicate(timeout=900)
        job = store.jobs.get(job_id)
        assert job.status == JobStatus.COMPLETED, err[-2000:]
        assert store.samples.count(job_id=job_id) == spec.n_total == job.n_done
        assert_store_checks(store)
    finally:
        store.close()
