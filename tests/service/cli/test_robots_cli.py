"""`hopper robots list|show|add` as a user runs them, and --robot on the commands that compute or read rows."""

import json
import math

import pytest
from click.testing import CliRunner

from service.cli import cli


@pytest.fixture
def run(tmp_path):
    runner = CliRunner()
    db = f"sqlite:///{tmp_path / 'h.db'}"
    return lambda *args: runner.invoke(cli, [str(a) for a in args] + ["--db", db], catch_exceptions=False)


def test_add_list_show(run, tmp_path):
    res = run("robots", "add", "--preset", "small", "--json")
    assert res.exit_code == 0, res.output
    small = json.loads(res.stdout)
    assert small["params"]["m"] == 10.0 and small["params"]["k"] == 8000.0
    res = run("robots", "add", "--scale-from", "paper", "--lam", "2", "--mu", "8", "--name", "big", "--json")
    big = json.loads(res.stdout)
    # lam 2, mu 8 by hand: a 2 m leg, 640 kg, k 32000 * 8 / 2; speeds * sqrt(2), heights * 2
    assert (big["params"]["l0"], big["params"]["m"], big["params"]["k"]) == (2.0, 640.0, 128000.0)
    assert math.isclose(big["xdot_range"][1], 7 * math.sqrt(2)) and big["y_range"] == [2.0, 4.0]
    spec = tmp_path / "r.json"
    spec.write_text(json.dumps({"name": "filed", "params": {"m": 60.0}, "p_c_max": 8000.0}))
    res = run("robots", "add", "--file", spec, "--p-r-max", "7000", "--json")
    filed = json.loads(res.stdout)
    assert (filed["params"]["m"], filed["p_c_max"], filed["p_r_max"]) == (60.0, 8000.0, 7000.0)
    res = run("robots", "add", "--name", "flags", "--m", "40", "--l0", "0.8", "--y", "0.8", "1.6", "--theta", "-0.4",
              "0.9", "--json")
    flags = json.loads(res.stdout)
    assert flags["params"]["l0"] == 0.8 and flags["y_range"] == [0.8, 1.6] and flags["theta"] == [-0.4, 0.9]
    names = [r["name"] for r in json.loads(run("robots", "list", "--json").stdout)]
    assert names == ["paper", "small", "big", "filed", "flags"]
    shown = json.loads(run("robots", "show", "small", "--json").stdout)
    assert shown["usage"] == {} and shown["id"] == small["id"]
    table = run("robots", "show", "paper")
    assert table.exit_code == 0 and "32000 N/m" in table.stdout


def test_mistakes_are_one_line_with_their_exit_status(run, tmp_path):
    assert run("robots", "add", "--preset", "small").exit_code == 0
    res = run("robots", "add", "--preset", "small")
    assert res.exit_code == 1 and "exists already" in res.stderr
    res = run("robots", "add", "--name", "low", "--y", "0.5", "2")
    assert res.exit_code == 2 and res.stderr.startswith("error: --y (y_range): its lowest apex height 0.5 m is below")
    res = run("robots", "add", "--name", "neg", "--m", "-3")
    assert res.exit_code == 2 and "--m" in res.stderr
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    res = run("robots", "add", "--file", bad)
    assert res.exit_code == 2 and "must hold a JSON object" in res.stderr
    res = run("robots", "show", "ghost")
    assert res.exit_code == 2 and "no robot named 'ghost'" in res.stderr
    res = run("jobs", "list", "--robot", "ghost")
    assert res.exit_code == 2 and "no robot named 'ghost'" in res.stderr
    names = [r["name"] for r in json.loads(run("robots", "list", "--json").stdout)]
    assert names == ["paper", "small"]  # nothing half-stored


def test_the_model_commands_take_the_robot(run):
    # the limit cycle through the image of (3, 1.5) on small is the paper's: the same foot angle (dynamic similarity)
    paper = json.loads(run("limit-cycle", "3", "1.5", "--json").stdout)
    assert run("robots", "add", "--preset", "small").exit_code == 0
    x, y = 3 * math.sqrt(0.5), 0.75
    small = json.loads(run("limit-cycle", x, y, "--robot", "small", "--json").stdout)
    assert abs(small["theta_star"] - paper["theta_star"]) < 1e-8 and abs(small["mcot"] - paper["mcot"]) < 1e-8
    res = run("limit-cycle", "3", "1.5", "--robot", "ghost")
    assert res.exit_code == 2 and "no robot named 'ghost'" in res.stderr


def test_a_robot_in_use_is_not_deleted(run, ray_cluster):
    assert run("robots", "add", "--preset", "small").exit_code == 0
    res = run("optimise", "--robot", "small", "--fixed-point", "2.4749,0.65", "--grid", "2x4", "--json")
    assert res.exit_code == 0, res.output
    job = json.loads(res.stdout)["job"]
    assert job["status"] == "completed" and job["parameters"]["settings"]["params"]["l0"] == 0.5
    listed = json.loads(run("jobs", "list", "--robot", "small", "--json").stdout)
    assert [j["id"] for j in listed] == [job["id"]] and json.loads(run("jobs", "list", "--robot", "paper",
                                                                       "--json").stdout) == []
    res = run("robots", "delete", "small")
    assert res.exit_code == 1 and "is used by 1 job" in res.stderr
    assert run("robots", "add", "--name", "spare").exit_code == 0
    assert run("robots", "delete", "spare").exit_code == 0
    assert [r["name"] for r in json.loads(run("robots", "list", "--json").stdout)] == ["paper", "small"]
