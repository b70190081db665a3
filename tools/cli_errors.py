"""The CLI's bad-input cases: each command line, its exit status and a phrase of its one-line answer.
tests/service/cli/test_errors.py runs them; tools/gendocs.py writes their answers to docs/usage/errors.md."""

from __future__ import annotations

import re
from pathlib import Path

BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe"

#: the files the cases read, written into a temporary folder ({d})
FILES = {
    "binary.csv": BINARY,
    "sim.csv": b"xdot,y,theta,p_c,p_r\n2,1.3,0.16,0,0\n",
    "pred.csv": b"fixed_xdot,fixed_y,xdot,y\n3,1.5,3.2,1.5\n",
    "quote.csv": b'xdot,y,theta,p_c,p_r\n"2,1.3,0.16,0,0\n',
}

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


def write_files(folder: Path) -> Path:
    for name, data in FILES.items():
        (folder / name).write_bytes(data)
    return folder


def argv(args: tuple[str, ...], folder: Path) -> list[str]:
    """The case's arguments with its folder and empty database filled in."""
    return [a.format(d=folder, db=f"sqlite:///{folder / 'h.db'}") for a in args]


def run(args: tuple[str, ...], folder: Path):
    """The `hopper` command run in-process on one case: click's result (exit_code, stderr, output)."""
    from click.testing import CliRunner

    from service.cli import cli

    return CliRunner().invoke(cli, argv(args, folder), prog_name="hopper", catch_exceptions=False)


def shown(text: str, folder: Path) -> str:
    """A command line or answer as the docs show it: DIR for the folder, EMPTY.db for its database, VERSION for
    the installed pydantic's in the address of its error pages (so that an upgrade does not change the page)."""
    text = text.replace(f"sqlite:///{folder / 'h.db'}", "sqlite:///EMPTY.db").replace(str(folder), "DIR")
    return re.sub(r"errors\.pydantic\.dev/[0-9.]+/", "errors.pydantic.dev/VERSION/", text)
