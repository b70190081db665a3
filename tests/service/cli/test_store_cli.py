"""`hopper optimise`, `jobs`, `db` as a user runs them (in-process, on the session's Ray cluster)."""

import csv
import io
import json
import sqlite3

import pytest
from click.testing import CliRunner

from service.cli import cli


@pytest.fixture
def run():
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_optimise_then_inspect(tmp_path, run, ray_cluster):
    db = f"sqlite:///{tmp_path / 'h.db'}"
    res = run("optimise", "--fixed-point", "3,1.5", "--grid", "2x4", "--db", db, "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["job"]["status"] == "completed" and out["job"]["n_done"] == 8
    assert out["fixed_points"][0]["n_feasible"] == 8
    job_id = out["job_id"]

    lst = json.loads(run("jobs", "list", "--db", db, "--json").stdout)
    assert {"id", "status", "n_total", "n_done"} <= set(lst[0]) and lst[0]["id"] == job_id
    show = json.loads(run("jobs", "show", job_id, "--db", db, "--json").stdout)
    assert show["parameters"]["sampler"] == {"kind": "grid", "level_values": [0.0, 1.0], "angles": 4}  # 2 levels on [0, c]

    exp = run("db", "export", "--job", job_id, "--db", db)
    rows = list(csv.DictReader(io.StringIO(exp.stdout)))
    assert len(rows) == 8 and rows[0]["fixed_xdot"] == "3.0"
    # the filters of GET /samples.csv: the centre rows (level 0) of the fixed point named by coordinates
    exp = run("db", "export", "--fixed-point", "3,1.5", "--level", "0", "--db", db)
    rows = list(csv.DictReader(io.StringIO(exp.stdout)))
    assert exp.exit_code == 0 and len(rows) == 4 and {r["level"] for r in rows} == {"0.0"}
    assert run("db", "export", "--infeasible-only", "--job", job_id, "--db", db).stdout.count("\n") == 1  # header
    # plain sqlite3 sees the same table through the view
    con = sqlite3.connect(tmp_path / "h.db")
    n, feas = con.execute("SELECT count(*), sum(feasible) FROM optimisation_table WHERE job_id = ?", (job_id,)).fetchone()
    assert (n, feas) == (8, 8)
    stats = json.loads(run("db", "stats", "--db", db, "--json").stdout)
    assert stats["samples"] == 8 and stats["revision"] == "0017"
    # resuming a finished job recomputes nothing
    again = json.loads(run("optimise", "--resume", job_id, "--db", db, "--json").stdout)
    assert again["job"]["n_done"] == 8


@pytest.mark.parametrize("args,message", [
    (("optimise",), "give --paper, --fixed-point"),
    (("optimise", "--fixed-point", "3;1.5"), "two numbers XDOT,Y"),
    (("optimise", "--fixed-point", "3,1.5", "--grid", "5by21"), "--grid must look like 5x21"),
    (("optimise", "--fixed-point", "3,1.5", "--alpha", "1.5"), "--alpha: Input should be less than or equal to 1"),
    (("optimise", "--resume", "42"), "no job with id 42"),
    (("jobs", "show", "42"), "no job with id 42"),
])
def test_bad_requests(tmp_path, run, args, message):
    res = run(*args, "--db", f"sqlite:///{tmp_path / 'h.db'}")
    lines = res.stderr.strip().splitlines()
    # the contract of tests/service/cli/test_errors.py: one line on stderr, nothing on stdout, no traceback
    assert res.exit_code == 2, res.stderr  # a bad request (1 is for work that failed)
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], res.stderr
    assert res.stdout == "" and "Traceback" not in res.output
