"""`hopper train`, `validate`, `predict`, `policies list` as a user runs them."""

import csv
import io
import json
import sqlite3

import numpy as np
import pytest
from click.testing import CliRunner

from db.store import Store
from service.cli import cli
from tests.helpers import store_paper_table


@pytest.fixture
def db(tmp_path):
    url = f"sqlite:///{tmp_path / 'h.db'}"
    store = Store(url)
    store.migrate()
    store_paper_table(store)
    return url


@pytest.fixture
def run():
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_train_on_a_sample(db, run, tmp_path):
    # --sample N: a seeded N of the 521 feasible rows; the policy's row says how many of how many
    res = run("train", "--db", db, "--epochs", "20", "--ensemble", "1", "--sample", "200", "--cpus", "1",
              "--checkpoint-dir", tmp_path / "ck", "--no-funnels", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    meta = Store(db).policies.get(out["policy_id"]).meta
    assert out["n_rows"] == 200 and meta["trained_on"]["table_rows"] == 521 and meta["config"]["cpus"] == 1
    assert run("train", "--db", db, "--sample", "0", "--no-funnels").exit_code == 2


def test_train_validate_predict(db, run, tmp_path):
    res = run("train", "--db", db, "--epochs", "100", "--ensemble", "1", "--checkpoint-dir", tmp_path / "ck", "--no-funnels",
              "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["policy_id"] == 1 and out["n_rows"] == 521 and len(out["validation"]) == 3
    assert (tmp_path / "ck" / "policy-0001.safetensors").exists()
    lst = json.loads(run("policies", "list", "--db", db, "--json").stdout)
    assert lst[0]["id"] == 1 and lst[0]["sha256"] == out["sha256"]
    jobs = json.loads(run("jobs", "list", "--db", db, "--json").stdout)
    assert jobs[0]["kind"] == "train" and jobs[0]["status"] == "completed"

    png = tmp_path / "fig5.png"
    val = json.loads(run("validate", "--db", db, "--fixed-point", "3,1.5", "--grid", "3x8", "--steps", "2",
                         "--plot", png, "--json").stdout)
    assert val["results"][0]["n"] == 24 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    src = tmp_path / "in.csv"
    src.write_text("fixed_xdot,fixed_y,xdot,y\n3,1.5,3.2,1.55\n4,1.4,3.5,1.3\n")
    rows = list(csv.DictReader(io.StringIO(run("predict", "--db", db, "--input", src).stdout)))
    assert [list(r) for r in rows][0] == ["fixed_xdot", "fixed_y", "xdot", "y", "theta", "p_c", "p_r"]
    # the trained policy's controls (its checkpoint file's), to the digits the CSV prints
    from workers.policy import load_checkpoint_file

    want = load_checkpoint_file(tmp_path / "ck" / "policy-0001.safetensors")([[3, 1.5], [4, 1.4]], [[3.2, 1.55], [3.5, 1.3]])
    got = np.array([[float(r[k]) for k in ("theta", "p_c", "p_r")] for r in rows])
    assert got.shape == (2, 3) and np.allclose(got, want, rtol=1e-9, atol=1e-12), (got, want)


@pytest.mark.parametrize("content,message", [
    ("fixed_xdot,fixed_y,xdot,y\n3,1.5,3.2,1.55\n3,1.5,zz,1.5\n", "line 3, column xdot: 'zz' is not a number"),
    ("fixed_xdot,fixed_y,xdot\n3,1.5,3.2\n", "line 1: missing column(s) y"),
    ("fixed_xdot,fixed_y,xdot,y\n3,1.5,3.2\n", "line 2: expected 4 fields, found 3"),
])
def test_predict_rejects_malformed_files(db, run, tmp_path, content, message):
    src = tmp_path / "bad.csv"
    src.write_text(content)
    res = run("predict", "--db", db, "--input", src)
    assert res.exit_code == 2 and message in res.stderr


def test_no_policy_yet(run, tmp_path):
    res = run("validate", "--db", f"sqlite:///{tmp_path / 'empty.db'}")
    assert res.exit_code == 1 and "no policy has been trained yet: run `hopper train`" in res.stderr


def test_train_without_table(run, tmp_path):
    res = run("train", "--db", f"sqlite:///{tmp_path / 'empty.db'}")
    assert res.exit_code == 1 and "no optimisation job to train on" in res.stderr


def test_execute_plans_first_and_runs_trials(db, run, tmp_path):
    assert run("train", "--db", db, "--epochs", "100", "--ensemble", "1", "--checkpoint-dir", tmp_path / "ck", "--no-funnels",
               "--json").exit_code == 0
    res = run("execute", "--from", "2,1.3", "--to", "5,1.3", "--planner", "rrt-robust", "--trials", 3, "--plant", "fast",
              "--push-sigma", 0.1, "--db", db, "--plot", tmp_path / "e.png", "--animate", tmp_path / "e.gif", "--json")
    assert res.exit_code == 0, res.output
    ex = json.loads(res.stdout)
    assert ex["summary"]["trials"] == 3 and (tmp_path / "e.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "e.gif").read_bytes()[:3] == b"GIF"
    again = run("execute", "--plan", ex["plan_id"], "--trials", 2, "--plant", "fast", "--db", db)
    assert again.exit_code == 0 and "success at the plan's end" in again.stdout
    con = sqlite3.connect(db.removeprefix("sqlite:///"))
    shown_id, rate, trials = con.execute("SELECT id, success_rate, trials FROM executions ORDER BY id DESC LIMIT 1"
                                         ).fetchone()
    trials = json.loads(trials)
    assert rate == sum(t["success"] for t in trials) / len(trials) > 0  # (0 % would read the same either way)
    hold_rate = sum(t["success_after_hold"] for t in trials) / len(trials)
    assert f"execution {shown_id} of plan" in again.stdout
    row = next(line for line in again.stdout.splitlines() if line.count("%") >= 2)  # the table's one row
    assert [c.strip() for c in row.split("│")[1:3]] == [f"{100 * rate:.1f} %", f"{100 * hold_rate:.1f} %"], \
        again.stdout  # the stored rates, in percent
    ms = [s["solve_ms"] for t in trials for s in t["records"]] if trials and "records" in trials[0] else None
    assert "decision ms p50 / p99" in again.stdout
    if ms:  # the stored decisions' median and 99th percentile, as the table shows them
        import numpy as np
        assert f"{np.median(ms):.2f} / {np.percentile(ms, 99):.2f}" in row
    assert run("execute", "--db", db).exit_code == 2  # neither --plan nor --from/--to


def test_validate_funnels_runs_a_funnels_job_once_then_shows_the_stored_levels(db, run, tmp_path, ray_cluster):
    assert run("train", "--db", db, "--epochs", "100", "--ensemble", "1", "--checkpoint-dir", tmp_path / "ck",
               "--no-funnels").exit_code == 0
    png = tmp_path / "funnels.png"
    res = run("validate", "--funnels", "--db", db, "--fixed-point", "2,1.6", "--fixed-point", "4,1.6", "--samples", 300,
              "--plot", png, "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["policy_id"] == 1 and [f["fixed_xdot"] for f in out["funnels"]] == [2.0, 4.0]
    assert all(f["n"] == 300 and f["method"] == "hybrid" and 0 <= f["c_star"] <= 1 for f in out["funnels"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    jobs = json.loads(run("jobs", "list", "--db", db, "--json").stdout)
    assert jobs[0]["kind"] == "funnels" and jobs[0]["status"] == "completed"
    # the second time: the stored levels, no new job
    table = run("validate", "--funnels", "--db", db)
    assert table.exit_code == 0 and "verified funnels" in table.stdout and "(2, 1.6)" in table.stdout
    assert len(json.loads(run("jobs", "list", "--db", db, "--json").stdout)) == len(jobs)
