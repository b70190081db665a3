"""Positive runs of `hopper plan`, `hopper scenarios` and `hopper jobs resume` as a user runs them,
each checked against truth computed here: the plan's steps re-simulated on the reference path and the
row it logged, read with plain sqlite3; the scenarios against the paper's list and a plan of each; a
resumed job's rows against the ones it had before they were lost."""

import json
import re
import sqlite3

import pytest
from click.testing import CliRunner
from sqlalchemy import text

from db.records import JobStatus
from db.store import Store
from service.cli import cli
from service.cli.common import cli_advice
from service.planning.goal import GOAL_V
from service.usecases.plans import NOT_FOR_PUSHES
from tests.fitted import fitted_sqlite_store
from workers.model import DEFAULT_PARAMS, OrbitalLyapunov
from workers.model.reference import step_reference
from workers.reference_data import PAPER_SCENARIOS

L = OrbitalLyapunov()
#: the longest budget a plan may have: on a busy machine the default 2 s can end a plan the scenarios find
UNHURRIED = ("--time-budget-ms", 10_000)


@pytest.fixture
def run():
    runner = CliRunner()
    return lambda *args: runner.invoke(cli, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    """A SQLite store with the paper's table and the session's fitted policy (shared by this module's plans)."""
    return fitted_sqlite_store(tmp_path_factory.mktemp("cli"))


def test_hopper_plan_plans_verifies_and_logs_the_plan(db, run):
    res = run("plan", "--from", "2,1.3", "--to", "5,1.3", *UNHURRIED, "--db", f"sqlite:///{db}", "--json")
    assert res.exit_code == 0, res.output
    plan = json.loads(res.stdout)
    assert plan["status"] == "found" and plan["verification"]["verified"], plan["status"]
    x = (2.0, 1.3)
    for s in plan["steps"]:  # each step chains from the last and lands where the reference path puts it
        assert s["state"] == pytest.approx(x, abs=1e-12)
        status, v = step_reference(*s["state"], *s["control"], DEFAULT_PARAMS)
        assert status == 0 and (v["next_xdot"], v["next_y"]) == pytest.approx(s["next_state"], abs=1e-5)
        x = s["next_state"]
    assert L.at(x, (5.0, 1.3)) <= GOAL_V
    con = sqlite3.connect(db)
    found, steps = con.execute("SELECT found, n_steps FROM plans WHERE id = ?", (plan["id"],)).fetchone()
    assert (found, steps) == (1, plan["n_steps"])
    shown = run("plan", "--from", "2,1.3", "--to", "5,1.3", *UNHURRIED, "--db", f"sqlite:///{db}")
    assert shown.exit_code == 0 and f"(2, 1.3) -> (5, 1.3): found, {plan['n_steps']} steps" in shown.stdout
    assert "reference re-simulation: verified" in shown.stdout
    # trial defect (issue 32): a found plan's text gave no planning budget (its JSON's planning_budget_ms)
    assert re.search(r"[0-9.]+ ms of a (8999|9000) ms planning budget", " ".join(shown.stdout.split())), shown.stdout
    assert con.execute("SELECT count(*) FROM plans").fetchone()[0] == 2  # one row per run


def test_hopper_scenarios_plans_the_papers_four(db, run):
    res = run("scenarios", "--seeds", "1", "--planner", "rrt-goal", "--db", f"sqlite:///{db}", "--json")
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)["scenarios"]
    assert [(tuple(r["start"]), tuple(r["goal"]), r["paper_steps"]) for r in rows] == \
        [(tuple(s), tuple(g), n) for s, g, n in PAPER_SCENARIOS]
    for r in rows:
        assert r["planner"] == "rrt-goal" and r["n"] == 1 and r["verified"] <= r["found"]
        # the same scenario planned alone, seed 0: the steps the table reports
        one = json.loads(run("plan", "--from", "{},{}".format(*r["start"]), "--to", "{},{}".format(*r["goal"]),
                             "--planner", "rrt-goal", "--seed", 0, *UNHURRIED, "--db", f"sqlite:///{db}", "--json").stdout)
        assert r["found"] == int(one["found"])
        assert r["median_steps"] == (one["n_steps"] if one["found"] else None)
        assert r["verified"] == int(one["found"] and one["verification"]["verified"])
    assert sum(r["found"] for r in rows) >= 3  # the policy does plan the paper's scenarios


def test_hopper_jobs_resume_finishes_a_cancelled_job_without_recomputing_its_rows(tmp_path, run, ray_cluster):
    url = f"sqlite:///{tmp_path / 'h.db'}"
    first = json.loads(run("optimise", "--fixed-point", "3,1.5", "--grid", "2x4", "--db", url, "--json").stdout)
    job_id = first["job_id"]
    store = Store(url)
    before = {(r.fixed_point_id, r.ic_index): r for r in store.samples.page(job_id=job_id)}
    assert len(before) == 8
    # lose half the rows and cancel, as a Ctrl-C'd driver leaves a job (plain SQL, as a user would)
    with store.engine.begin() as c:
        c.execute(text("DELETE FROM samples WHERE job_id = :j AND ic_index >= 4"), {"j": job_id})
    store.jobs.update(job_id, status=JobStatus.CANCELLED, n_done=4)
    res = run("jobs", "resume", job_id, "--db", url)
    assert res.exit_code == 0, res.output
    assert res.stdout.strip().endswith(f"job {job_id}: completed")
    after = {(r.fixed_point_id, r.ic_index): r for r in store.samples.page(job_id=job_id)}
    assert set(after) == set(before) and store.jobs.get(job_id).n_done == 8
    for key, old in before.items():
        new = after[key]
        if key[1] < 4:  # kept: the very row, not recomputed
            assert (new.id, new.created_at) == (old.id, old.created_at)
        else:  # recomputed: the same solution of the same problem
            assert new.created_at > old.created_at
            assert (new.theta, new.p_c, new.p_r) == pytest.approx((old.theta, old.p_c, old.p_r), rel=1e-6, abs=1e-6)
    again = run("jobs", "resume", job_id, "--db", url)  # a completed job: resumed, nothing recomputed
    assert again.exit_code == 0 and again.stdout.strip().endswith(f"job {job_id}: completed")
    assert {k: (r.id, r.created_at) for k, r in after.items()} == \
        {(r.fixed_point_id, r.ic_index): (r.id, r.created_at) for r in store.samples.page(job_id=job_id)}
    store.close()


def test_hopper_plan_stores_the_planner_options_it_was_given(db, run):
    from service.usecases.plan_requests import planner_config

    res = run("plan", "--from", "2,1.3", "--to", "5,1.3", "--planner", "sst", "--objective", "steps", "--margin",
              "--max-step-v", 0.7, "--clearance", 0.25, "--max-nodes", 50, "--no-verify", "--db", f"sqlite:///{db}",
              "--json")
    assert res.exit_code == 0, res.output
    plan_id = json.loads(res.stdout)["id"]
    stored = json.loads(sqlite3.connect(db).execute("SELECT request FROM plans WHERE id = ?", (plan_id,)).fetchone()[0])
    given = {"planner": "sst", "objective": "steps", "margin": True, "max_step_v": 0.7, "clearance": 0.25}
    assert {k: stored.get(k) for k in given} == given, stored
    config = planner_config(stored)  # what the plan's replans are made with
    assert (config.planner, config.options.objective, config.options.margin, config.max_step_v, config.clearance) == \
        ("sst", "steps", True, 0.7, 0.25)


def test_hopper_execute_under_pushes_of_an_sst_plan_of_least_energy_gives_its_advice(db, run):
    url = f"sqlite:///{db}"
    res = run("plan", "--from", "2,1.3", "--to", "5,1.3", "--planner", "sst", "--max-nodes", 300, *UNHURRIED,
              "--no-verify", "--db", url, "--json")
    plan = json.loads(res.stdout)
    assert plan["found"], plan["status"]
    pushed = run("execute", "--plan", plan["id"], "--trials", 1, "--hold", 0, "--plant", "fast", "--push-sigma", 0.1,
                 "--db", url)
    # trial defect (issue 32): the CLI's advice said REST's "margin": true; it names the flag (REST keeps the field)
    assert pushed.exit_code == 0 and f"advice: {cli_advice(NOT_FOR_PUSHES)}" in pushed.stdout, pushed.output
    assert "plan again with --margin (sst" in pushed.stdout and '"margin"' not in pushed.stdout
    still = run("execute", "--plan", plan["id"], "--trials", 1, "--hold", 0, "--plant", "fast", "--db", url)
    assert still.exit_code == 0 and "advice:" not in still.stdout  # no pushes: nothing to say


def test_hopper_execute_refuses_a_trial_it_will_not_run_before_running_any(db, run, tmp_path):
    url = f"sqlite:///{db}"
    plan = json.loads(run("plan", "--from", "2,1.3", "--to", "3,1.3", *UNHURRIED, "--no-verify", "--db", url,
                          "--json").stdout)
    con = sqlite3.connect(db)
    before = con.execute("SELECT count(*) FROM executions").fetchone()[0]
    for index in (2, -1):
        res = run("execute", "--plan", plan["id"], "--trials", 2, "--hold", 0, "--plant", "fast",
                  "--animate", tmp_path / "x.gif", "--trial", index, "--db", url)
        assert res.exit_code == 2 and f"--trial {index}: the execution runs 2 trials" in res.stderr, res.output
    assert con.execute("SELECT count(*) FROM executions").fetchone()[0] == before  # nothing ran, nothing stored
    assert not (tmp_path / "x.gif").exists()


def test_a_plans_advice_names_the_cli_flags(db, run):
    # trial defect (issue 32): the advice shown by the CLI named REST fields ("margin", "clearance")
    res = run("plan", "--from", "6.9,1.5", "--to", "5,1.5", "--planner", "rrt-robust", "--max-nodes", 50, "--no-verify",
              "--db", f"sqlite:///{db}")
    assert res.exit_code == 0, res.output
    advice = " ".join(res.stdout.split()).partition("advice: ")[2]
    assert advice.startswith("the start lies within the margin"), res.stdout
    assert "sst's with --margin, or the --clearance asked for" in advice and "a smaller --clearance (0 keeps none)" in \
        advice and '"' not in advice
    js = json.loads(run("plan", "--from", "6.9,1.5", "--to", "5,1.5", "--planner", "rrt-robust", "--max-nodes", 50,
                        "--no-verify", "--db", f"sqlite:///{db}", "--json").stdout)
    assert '"margin": true' in js["advice"] and "--" not in js["advice"]  # JSON: the answer as REST gives it


def test_flag_named_says_a_quoted_field_and_its_value_as_the_flag():
    from service.cli.common import flag_named

    flags = {"margin": "--margin", "funnels": "--funnels", "terrain": "--terrain", "clearance": "--clearance"}
    for msg, said in [('plan with "margin": true or not', "plan with --margin or not"),
                      ('or plan with "funnels": "assumed"', "or plan with --funnels assumed"),
                      ('a smaller "clearance" (0 keeps none)', "a smaller --clearance (0 keeps none)"),
                      ('"clearance": 0.5, then', "--clearance 0.5, then"),
                      ('with "terrain": start is [X, xdot, Y]', "with --terrain: start is [X, xdot, Y]"),
                      ('give "segments"', 'give "segments"')]:  # a field without a flag: as it was
        assert flag_named(msg, flags) == said, msg


def test_a_policy_without_verified_funnels_is_told_the_funnels_flag(db, run):
    # the use case's message names REST's "funnels": "assumed"; the CLI says its flag
    res = run("plan", "--from", "2,1.3", "--to", "5,1.3", "--funnels", "verified", "--db", f"sqlite:///{db}")
    assert res.exit_code == 1 and "or plan with --funnels assumed" in res.output and '"' not in res.output, res.output
