"""`hopper simulate` and `hopper limit-cycle` as a user runs them."""

import csv
import io
import json

import pytest
from click.testing import CliRunner

from service.cli import cli


@pytest.fixture
def run():
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, list(args), catch_exceptions=False)


def test_simulate_round_trip(tmp_path, run, paper_table):
    src = tmp_path / "in.csv"
    rows = [tuple(paper_table[k][i] for k in ("xdot", "y", "theta", "p_c", "p_r")) for i in (0, 200, 400)]
    with open(src, "w") as f:
        f.write("xdot,y,theta,p_c,p_r\n")
        for r in rows:
            f.write(",".join(repr(float(v)) for v in r) + "\n")
        f.write("2.0,0.9,0.1,0,0\n")  # apex below touchdown
    res = run("simulate", "--input", str(src))
    assert res.exit_code == 0
    out = list(csv.DictReader(io.StringIO(res.stdout)))
    assert list(out[0]) == ["xdot", "y", "theta", "p_c", "p_r", "next_xdot", "next_y", "mcot", "ok", "reason"]
    for row, i in zip(out[:3], (0, 200, 400)):
        assert row["ok"] == "true" and row["reason"] == "ok"
        assert abs(float(row["next_xdot"]) - paper_table["next_xdot"][i]) < 1e-7
        assert abs(float(row["mcot"]) / paper_table["mcot"][i] - 1) < 1e-6
    assert out[3]["ok"] == "false" and "touchdown" in out[3]["reason"] and out[3]["next_xdot"] == ""
    dst = tmp_path / "out.csv"
    assert run("simulate", "--input", str(src), "--output", str(dst)).exit_code == 0
    assert dst.read_text() == res.stdout


@pytest.mark.parametrize("content,message", [
    ("xdot,y,theta,p_c,p_r\n2,1.3,0.1,0,0\n2,1.3,abc,0,0\n", "line 3, column theta: 'abc' is not a number"),
    ("xdot,y,theta,p_c\n2,1.3,0.1,0\n", "line 1: missing column(s) p_r"),
    ("xdot,y,theta,p_c,p_r\n2,1.3,0.1,0\n", "line 2: expected 5 fields, found 4"),
    ("xdot,y,theta,p_c,p_r\n2,nan,0.1,0,0\n", "line 2, column y: 'nan' is not a finite number"),
    ("", "line 1: the file is empty"),
])
def test_simulate_rejects_malformed_files(tmp_path, run, content, message):
    src = tmp_path / "bad.csv"
    src.write_text(content)
    res = run("simulate", "--input", str(src))
    assert res.exit_code == 2
    assert message in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_limit_cycle_json(run, paper_limit_cycles):
    res = run("limit-cycle", "3", "1.5", "--json")
    assert res.exit_code == 0
    d = json.loads(res.stdout)
    assert abs(d["theta_star"] - paper_limit_cycles["theta_star"][2]) < 1e-8
    assert 0.5 < d["mcot"] < 1.0


def test_limit_cycle_none(run):
    res = run("limit-cycle", "--", "-1", "1.3")
    assert res.exit_code == 1 and "no limit cycle" in res.stderr
