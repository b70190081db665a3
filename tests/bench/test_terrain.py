"""bench/terrain.py end to end on one short course (stepping stones, 0.1 m gaps, the goal 3 m on): a plan made once
and followed by both plan methods, a course without a plan counted as "no plan", and the table, the plans' table and
the figure naming every method. The truth: the course's ground (the hopper ends beyond the goal position), the goal
gait's own limit cycle (energy per metre), the resumed run's state file."""

import json
import sys

import pytest

from bench import terrain as bench
from bench import terrain_report
from bench.terrain_plans import NO_PLAN, PLAN_METHODS
from workers.model import find_limit_cycle, make_propagator

GOAL_X = 3.0
ONE_LEVEL = {"stones": ("stones", "gap", (0.1,), {"stone": 0.6})}
CFG = {"plant": "fast", "start": [2.0, 1.3], "goal": [2.0, 1.3], "goal_x": GOAL_X, "db": False,
       "stairs_direction": "updown", "planner": "rrt-goal", "plan_nodes": 300, "nmpc_budget_ms": 5.0}


@pytest.fixture(scope="module")
def plan_row():
    bench._init(None)
    return bench.plan_task(("stones", 0.1, 0, CFG))


def test_a_plan_is_made_on_the_course_and_followed_by_both_plan_methods(plan_row):
    assert plan_row["found"] and plan_row["plan"] == ["stones", 0.1, 0]
    assert plan_row["n_steps"] == len(plan_row["steps"]) >= 2 and plan_row["nodes"] >= plan_row["n_steps"] + 1
    # the goal gait's cycle: its energy per metre on flat ground, which a hop over level stones is close to
    cycle = find_limit_cycle(*CFG["goal"])
    step = make_propagator("fast").propagate(tuple(CFG["goal"]), cycle.control)
    per_metre = step.energy / step.distance
    for method in PLAN_METHODS:
        row = bench.trial(("stones", 0.1, 0.0, method, 0, CFG, plan_row))
        assert row["success"] and row["failure"] is None, row
        assert row["distance"] >= GOAL_X and row["steps"] >= plan_row["n_steps"]
        assert len(row["ms"]) == row["steps"] and row["wall_s"] > 0
        assert 0.5 * per_metre < row["energy"] / row["distance"] < 2.0 * per_metre
    terrain = bench.terrain_of("stones", 0.1, 0)
    assert len(terrain.gaps()) >= 1  # a course with gaps to cross, not flat ground


def test_a_course_without_a_plan_fails_as_no_plan():
    bench._init(None)
    row = bench.plan_task(("stones", 0.1, 0, {**CFG, "plan_nodes": 1}))  # no room for the steps to the goal
    assert not row["found"] and row["steps"] == []
    trial = bench.trial(("stones", 0.1, 0.0, "plan-foothold", 0, CFG, row))
    assert not trial["success"] and trial["failure"] == NO_PLAN and trial["steps"] == 0
    results = {tuple(trial["key"]): trial}
    text = terrain_report.report(results, {("stones", 0.1, 0): row}, ["stones"], [0.0], ["plan-foothold"], 1,
                                 CFG)
    assert f"0.0 % of 1 (1 {NO_PLAN})" in text and f"{NO_PLAN} 1" in text and "0 of 1" in text


def test_the_bench_runs_every_method_and_resumes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bench, "FAMILIES", ONE_LEVEL)
    monkeypatch.setattr(terrain_report, "FAMILIES", ONE_LEVEL)
    state, fig = tmp_path / "state.jsonl", tmp_path / "terrain.png"
    argv = ["bench.terrain", "--courses", "1", "--families", "stones", "--sigmas", "0", "--plant", "fast",
            "--goal-x", str(GOAL_X), "--nmpc-budget-ms", "5", "--processes", "1", "--plan-nodes", "300",
            "--state", str(state), "--figure", str(fig)]
    monkeypatch.setattr(sys, "argv", argv)
    bench.main()
    out = capsys.readouterr().out
    header = next(ln for ln in out.splitlines() if ln.startswith("| family | level | push sigma"))
    assert [c.strip() for c in header.strip("|").split("|")][3:-1] == list(bench.METHODS)
    for m in bench.METHODS:  # each method's row of failures, decision times, energy and wall time
        assert any(ln.startswith(f"| {m} | 1 |") for ln in out.splitlines()), m
    assert "1 of 1" in out and fig.stat().st_size > 0
    rows = [json.loads(ln) for ln in state.read_text().splitlines()]
    assert sum("plan" in r for r in rows) == 1 and sum("key" in r for r in rows) == len(bench.METHODS)
    # a rerun reads them back and runs nothing more
    bench.main()
    again = capsys.readouterr().out
    assert f"{len(bench.METHODS)} trials and 1 plans already in" in again
    assert len(state.read_text().splitlines()) == len(rows)


def test_the_target_cells_alone(tmp_path, monkeypatch, capsys):
    # --cells targets: only (family, level, push sigma) of terrain_report.TARGETS run; the rest stays "-"
    state = tmp_path / "state.jsonl"
    argv = ["bench.terrain", "--courses", "1", "--families", "stones", "--sigmas", "0,0.2", "--plant", "fast",
            "--methods", "online-foothold", "--cells", "targets", "--goal-x", str(GOAL_X), "--nmpc-budget-ms", "5",
            "--processes", "1", "--state", str(state)]
    monkeypatch.setattr(sys, "argv", argv)
    bench.main()
    keys = [tuple(json.loads(ln)["key"]) for ln in state.read_text().splitlines() if '"key"' in ln]
    assert keys == [("stones", 0.3, 0.0, "online-foothold", 0)]
    rows = {ln.split("|")[2].strip() + "/" + ln.split("|")[3].strip(): ln.split("|")[4].strip()
            for ln in capsys.readouterr().out.splitlines() if ln.startswith("| stones |")}
    assert rows["gap 0.3/0"].endswith("of 1 (met)") or rows["gap 0.3/0"].endswith("of 1 (not met)")
    assert rows["gap 0.3/0.2"] == "-" and rows["gap 0.1/0"] == "-"
    # --report-only: the same table from the state, nothing run (the cells not in it stay "-")
    before = state.read_text()
    monkeypatch.setattr(sys, "argv", [a if a != "targets" else "all" for a in argv] + ["--report-only"])
    bench.main()
    again = {ln.split("|")[2].strip() + "/" + ln.split("|")[3].strip(): ln.split("|")[4].strip()
             for ln in capsys.readouterr().out.splitlines() if ln.startswith("| stones |")}
    assert state.read_text() == before and again == rows
