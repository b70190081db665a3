"""Every command, given bad input, answers with one line on standard error and exit status 2 (bad
input) or 1 (the work failed), never a traceback. README.md lists these cases and their answers."""

import pytest
from click.testing import CliRunner

from service.cli import cli

BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe"


@pytest.fixture
def files(tmp_path):
    (tmp_path / "binary.csv").write_bytes(BINARY)
    (tmp_path / "sim.csv").write_text("xdot,y,theta,p_c,p_r\n2,1.3,0.16,0,0\n")
    (tmp_path / "pred.csv").write_text("fixed_xdot,fixed_y,xdot,y\n3,1.5,3.2,1.5\n")
    (tmp_path / "quote.csv").write_text('xdot,y,theta,p_c,p_r\n"2,1.3,0.16,0,0\n')
    return tmp_path


#: (arguments, exit status, a phrase of the one-line message); {d} is a temporary folder, {db} an empty database there.
CASES = [
    (("frobnicate",), 2, "No such command 'frobnicate'"),
    (("plan", "--bogus"), 2, "No such option '--bogus'"),
    (("limit-cycle", "abc", "1.3"), 2, "'abc' is not a valid float"),
    (("limit-cycle", "--", "-1", "1.3"), 1, "no limit cycle at xdot=-1"),
    (("limit-cycle",), 2, "give XDOT and Y (or --paper)"),
    (("simulate", "--input", "{d}/binary.csv"), 2, "not a text file"),
    (("simulate", "--input", "{d}/missing.csv"), 2, "cannot read"),
    (("simulate", "--input", "{d}/quote.csv"), 2, "line 2"),
    (("simulate", "--input", "{d}/sim.csv", "--output", "/nonexistent/out.csv"), 2, "cannot write /nonexistent/out.csv"),
    (("simulate", "--input", "{d}/sim.csv", "--output", "{d}"), 2, "is a directory"),
    (("db", "stats", "--db", "foo://bar"), 2, "unsupported database 'foo'"),
    (("db", "stats", "--db", "mysql://root:pw@localhost/test"), 2, "unsupported database 'mysql'"),
    (("db", "stats", "--db", "not a url"), 2, "malformed database URL"),
    (("db", "stats", "--db", "postgresql://postgres:pw@127.0.0.1:1/x"), 1, "postgres:***@127.0.0.1:1/x"),
    (("db", "upgrade", "--db", "sqlite:////nonexistent/folder/h.db"), 1,
     "cannot migrate the SQLite database (sqlite:////nonexistent/folder/h.db: unable to open database file)"),
    (("db", "export", "--db", "{db}", "--job", "7"), 2, "no job with id 7"),
    (("db", "export", "--db", "{db}", "--job", "-7"), 2, "--job: Input should be greater than or equal to 1"),
    (("db", "export", "--db", "{db}", "--fixed-point", "3"), 2, "--fixed-point must be two numbers XDOT,Y"),
    (("db", "export", "--db", "{db}", "--fixed-point", "9,1.5"), 2, "no fixed point at (9, 1.5)"),
    (("db", "export", "--db", "{db}", "--level", "-1"), 2, "--level: Input should be greater than or equal to 0"),
    (("db", "export", "--db", "{db}", "--feasible-only", "--infeasible-only"), 2, "exclude each other"),
    (("optimise", "--db", "{db}"), 2, "give --paper, --fixed-point or --fixed-grid"),
    (("optimise", "--db", "{db}", "--fixed-point", "3;1.5"), 2, "--fixed-point must be two numbers XDOT,Y"),
    (("optimise", "--db", "{db}", "--fixed-point", "3,nan"), 2, "--fixed-point must be finite"),
    (("optimise", "--db", "{db}", "--fixed-point", "-1,1.5"), 2, "no limit cycle at xdot=-1"),
    (("optimise", "--db", "{db}", "--fixed-point", "3,1.5", "--grid", "100000x100000"), 2,
     "the limit is 1,000,000 (HOPPER_MAX_JOB_SOLVES)"),
    (("optimise", "--db", "{db}", "--fixed-point", "3,1.5", "--grid", "0x21"), 2, "--grid: Input should be greater than or equal to 1"),
    (("optimise", "--db", "{db}", "--fixed-point", "3,1.5", "--random", "0"), 2, "--random: Input should be greater than or equal to 1"),
    (("optimise", "--db", "{db}", "--fixed-point", "3,1.5", "--max-force", "-5"), 2, "--max-force: Input should be greater than or equal to 0"),
    (("optimise", "--db", "{db}", "--fixed-point", "3,1.5", "--seed", "-1"), 2, "--seed: Input should be greater than or equal to 0"),
    (("optimise", "--db", "{db}", "--fixed-point", "3,1.5", "--workers", "0"), 2, "--workers: Input should be greater than or equal to 1"),
    (("optimise", "--db", "{db}", "--fixed-grid", "1:7:0,1.2:1.8:3"), 2, "--fixed-grid must look like"),
    (("optimise", "--db", "{db}", "--levels", "0,x", "--fixed-point", "3,1.5"), 2, "--levels must be numbers"),
    (("optimise", "--db", "{db}", "--resume", "42"), 2, "no job with id 42"),
    (("jobs", "show", "abc", "--db", "{db}"), 2, "'abc' is not a valid integer"),
    (("jobs", "show", "--db", "{db}", "--", "-3"), 2, "no job with id -3"),
    (("jobs", "cancel", "99", "--db", "{db}"), 2, "no job with id 99"),
    (("jobs", "delete", "99", "--db", "{db}"), 2, "no job with id 99"),
    (("jobs", "list", "--db", "{db}", "--limit", "0"), 2, "--limit: Input should be greater than or equal to 1"),
    (("train", "--db", "{db}"), 1, "no optimisation job to train on"),
    (("train", "--db", "{db}", "--epochs", "0"), 2, "--epochs: Input should be greater than or equal to 1"),
    (("train", "--db", "{db}", "--job", "99"), 2, "no optimisation job with id 99"),
    (("validate", "--db", "{db}"), 1, "no policy has been trained yet"),
    (("validate", "--db", "{db}", "--policy", "abc"), 2, "--policy must be a policy id or 'latest'"),
    (("validate", "--db", "{db}", "--grid", "11by41"), 2, "--grid must look like 5x21"),
    (("validate", "--db", "{db}", "--steps", "-1"), 2, "--steps: Input should be greater than or equal to 0"),
    (("validate", "--db", "{db}", "--plot", "/nonexistent/f.png"), 2, "cannot write /nonexistent/f.png"),
    (("predict", "--db", "{db}", "--input", "{d}/binary.csv"), 2, "not a text file"),
    (("predict", "--db", "{db}", "--input", "{d}/pred.csv", "--policy", "0"), 2, "--policy must be a policy id (>= 1)"),
    (("plan", "--db", "{db}", "--from", "2,1.3", "--to", "5,1.3", "--seed", "-1"), 2,
     "--seed: Input should be greater than or equal to 0"),
    (("plan", "--db", "{db}", "--from", "2,0.9", "--to", "5,1.3"), 2, "--from: (2, 0.9) lies outside the planning box"),
    (("plan", "--db", "{db}", "--from", "2,1.3", "--to", "5,1.3", "--policy", "abc"), 2, "--policy must be a policy id"),
    (("plan", "--db", "{db}", "--from", "2,1.3", "--to", "5,1.3", "--max-nodes", "0"), 2,
     "--max-nodes: Input should be greater than or equal to 1"),
    (("plan", "--db", "{db}", "--from", "2,1.3", "--to", "5,1.3", "--time-budget-ms", "20000"), 2,
     "--time-budget-ms: Input should be less than or equal to 10000"),
    (("plan", "--db", "{db}", "--from", "2,1.3", "--to", "5,1.3"), 1, "no policy has been trained yet"),
    (("scenarios", "--db", "{db}", "--seeds", "0"), 2, "--seeds: Input should be greater than or equal to 1"),
    (("serve", "--port", "99999"), 2, "99999 is not in the range 0<=x<=65535"),
]


@pytest.mark.parametrize("args,status,phrase", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_input_gets_one_line_and_its_status(files, args, status, phrase):
    argv = [a.format(d=files, db=f"sqlite:///{files / 'h.db'}") for a in args]
    res = CliRunner().invoke(cli, argv, catch_exceptions=False)
    lines = res.stderr.strip().splitlines()
    assert res.exit_code == status, res.stderr
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in res.output, res.stderr
    assert phrase in lines[0]
    if any(":pw@" in a for a in argv):  # a URL's password is never printed, beside its mask or anywhere
        assert "pw" not in res.stdout + res.stderr, res.stderr


def test_a_bad_setting_in_the_environment_is_named(files, monkeypatch):
    monkeypatch.setenv("HOPPER_MAX_JOB_SOLVES", "lots")
    res = CliRunner().invoke(cli, ["jobs", "list", "--db", f"sqlite:///{files / 'h.db'}"], catch_exceptions=False)
    assert res.exit_code == 2 and res.stderr.startswith("error: HOPPER_MAX_JOB_SOLVES: Input should be a valid integer")


def test_help_is_not_an_error():
    res = CliRunner().invoke(cli, ["plan", "--help"], catch_exceptions=False)
    assert res.exit_code == 0 and "--from" in res.stdout
