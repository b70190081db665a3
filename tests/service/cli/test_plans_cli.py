"""`hopper plans list|show` on SQLite through the real store: the logged plans newest first, as GET /plans lists them
(the same use case), and one shown as `hopper plan` printed it; a missing id one line, exit 2."""

import json

import pytest
from click.testing import CliRunner

from service.cli import cli
from service.settings import Settings
from service.usecases import plans
from service.usecases.context import open_context
from tests.fitted import fitted_sqlite_store


@pytest.fixture
def run():
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    return f"sqlite:///{fitted_sqlite_store(tmp_path_factory.mktemp('plans-cli'))}"


def _rows(output: str) -> list[list[str]]:
    """A rich table's body rows, each a list of its cells."""
    lines = [line for line in output.splitlines() if line.startswith("│")]
    return [[c.strip() for c in line.strip("│").split("│")] for line in lines]


def test_plans_list_and_show(db, run, tmp_path):
    # trial defect (issue 32): no command listed the plans (GET /plans and the dashboard did)
    flat = ("plan", "--from", "2,1.3", "--to", "5,1.3", "--time-budget-ms", 10_000, "--db", db)
    path = tmp_path / "step.json"
    path.write_text(json.dumps({"segments": [[-3, 1.0, 0.0], [1.0, 30, 0.1]]}))
    on_file = ("plan", "--terrain", path, "--from", "0,2,1.3", "--to", "3,1.3", "--goal-x", 3, "--db", db)
    on_stairs = ("plan", "--terrain", "stairs", "--from", "0,2,1.3", "--to", "3,1.3", "--goal-x", 5, "--db", db)
    made = [run(*args) for args in (flat, on_file, on_stairs)]
    assert all(m.exit_code == 0 for m in made), [m.output for m in made]
    listed = run("plans", "list", "--db", db)
    assert listed.exit_code == 0, listed.output
    rows = _rows(listed.output)
    ids = [int(r[0]) for r in rows]
    assert ids == [3, 2, 1] and "plans (3; newest first" in listed.output  # newest first
    header = [c.strip() for c in next(line for line in listed.output.splitlines() if line.startswith("┃")).strip(
        "┃").split("┃")]
    assert header == ["id", "created", "robot", "terrain", "planner", "status", "steps", "elapsed ms"]
    stairs_id = json.loads(run("terrains", "show", "stairs", "--db", db, "--json").stdout)["id"]
    assert [r[2:4] for r in rows] == [["paper", f"{stairs_id} stairs"], ["paper", str(stairs_id - 1)],
                                      ["paper", "flat"]]  # the file's terrain: stored unnamed, by its id
    assert all(r[4] == "rrt-goal" and r[5] == "found" and int(r[6]) > 0 for r in rows), rows
    # each plan's planning time, as its own answer gave it (a column: the listing reads no JSON)
    made_ms = [json.loads(run("plans", "show", i, "--db", db, "--json").stdout)["elapsed_ms"] for i in ids]
    assert [r[7] for r in rows] == [f"{ms:.1f}" for ms in made_ms]
    # --limit, --json: the use case's page, as GET /plans answers it
    assert [int(r[0]) for r in _rows(run("plans", "list", "--limit", 1, "--db", db).output)] == [3]
    page = json.loads(run("plans", "list", "--limit", 2, "--db", db, "--json").stdout)
    ctx = open_context(Settings(database_url=db, run_jobs=False))
    try:
        assert page == plans.list_plans(ctx, plans.PlansQuery(limit=2)).model_dump(mode="json")
    finally:
        ctx.close()
    assert page["total"] == 3 and [p["id"] for p in page["items"]] == [3, 2]
    assert [p["id"] for p in json.loads(run("plans", "list", "--terrain", "stairs", "--db", db, "--json").stdout)[
        "items"]] == [3]
    # show: the plan as `hopper plan` printed it (text and JSON)
    for plan_id, m in zip((1, 2, 3), made):
        shown = run("plans", "show", plan_id, "--db", db)
        assert shown.exit_code == 0 and shown.stdout == m.stdout, (shown.output, m.output)
    again = json.loads(run(*flat[:-2], "--db", db, "--json").stdout)
    back = json.loads(run("plans", "show", again["id"], "--db", db, "--json").stdout)
    assert back["created_at"] is not None and {**back, "created_at": None} == again
    # mistakes: one line, exit 2
    missing = run("plans", "show", 999, "--db", db)
    assert missing.exit_code == 2 and missing.output == "error: no plan with id 999\n", missing.output
    for args, flag in [(("list", "--limit", 0), "--limit"), (("list", "--robot", "ghost"), "ghost"),
                       (("show", 0), "ID")]:
        out = run("plans", *args, "--db", db)
        assert out.exit_code == 2 and out.output.count("\n") == 1 and flag in out.output, (args, out.output)
