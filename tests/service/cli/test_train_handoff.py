"""`hopper train`'s chained funnels job with a real `hopper runner` up on SQLite: handed to it and followed, the
command saying so and the job's row naming that runner; with none up (or --here), claimed and run here, as it says."""

from __future__ import annotations

import json
import subprocess

import pytest

from db.records import JobKind, JobStatus
from db.store import Store
from tests.helpers import store_paper_table
from tests.service.cli.test_handoff import HOPPER, _runner, _stop, _up

TRAIN = ["train", "--epochs", "20", "--ensemble", "1", "--sample", "200", "--cpus", "1", "--funnel-samples", "300",
         "--json"]


def _train(db_url: str, tmp_path, *extra: str) -> tuple[dict, str, int]:
    proc = subprocess.Popen([HOPPER, *TRAIN, "--db", db_url, "--checkpoint-dir", str(tmp_path / "ck"), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out), err, proc.pid


def _funnels_row(store, out):
    job = store.jobs.get(out["funnels_job_id"])
    assert job.kind == JobKind.FUNNELS and job.status == JobStatus.COMPLETED
    return job


@pytest.mark.slow
def test_the_funnels_job_of_a_training_goes_where_the_command_says(tmp_path, ray_cluster):
    url = f"sqlite:///{tmp_path / 'h.db'}"
    store = Store(url)
    store.migrate()
    store_paper_table(store)
    alone, err, pid = _train(url, tmp_path)  # no runner up: run here, by the command's own process
    assert alone["funnels_ran"] == "ran here" and "running here" in err and "handed to" not in err
    assert _funnels_row(store, alone).runner.endswith(f"/{pid}")
    runner = _runner(url, ray_cluster)
    try:
        name = _up(store, runner)
        handed, err, pid = _train(url, tmp_path)
        what = f"job {handed['funnels_job_id']}: the funnels of policy {handed['policy_id']}"
        assert handed["funnels_ran"] == f"ran on {name}", err[-2000:]
        assert f"{what}, handed to {name}" in err and f"{what}, running here" not in err, err[-2000:]
        assert not _funnels_row(store, handed).runner.endswith(f"/{pid}")  # driven by the runner, not the command
    finally:
        _stop(runner)
    store.close()
