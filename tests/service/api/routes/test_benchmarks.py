"""POST /benchmarks and `hopper benchmark`: planners x scenarios x seeds, each run a stored plan whose
outcome the benchmark's row repeats, summarised per planner as the Planner Arena shows it."""

import json

from click.testing import CliRunner

from service.cli import cli

SCENARIO = "(2, 1.3) -> (5, 1.3)"


def test_a_benchmark_stores_every_run_as_a_plan_and_summarises_it_per_planner(client, trained):
    r = client.post("/benchmarks", json={"planners": ["rrt", "rrt-goal"], "scenarios": [SCENARIO], "seeds": 3,
                                         "max_nodes": 400})
    assert r.status_code == 201, r.text
    rep = r.json()
    assert rep["n_runs"] == len(rep["runs"]) == 6
    assert [(p["planner"], p["runs"]) for p in rep["planners"]] == [("rrt", 3), ("rrt-goal", 3)]
    for run in rep["runs"]:  # the row says what its plan says
        plan = client.get(f"/plans/{run['plan_id']}").json()
        assert (plan["status"], plan["n_steps"], plan["tree_size"], plan["planner"]) == \
               (run["status"], run["n_steps"], run["tree_size"], run["planner"])
        assert plan["request"]["seed"] == run["seed"] and plan["request"]["max_nodes"] == 400
    for p in rep["planners"]:
        mine = [x for x in rep["runs"] if x["planner"] == p["planner"]]
        assert p["failures"] == sum(not x["found"] for x in mine)
        assert sum(p["by_status"].values()) == p["runs"]
    assert client.get("/benchmarks").json()[0]["id"] == rep["id"]
    assert client.get(f"/benchmarks/{rep['id']}").json() == rep
    assert client.get("/benchmarks/99").status_code == 404


def test_a_benchmark_beyond_the_servers_limit_or_without_a_policy_is_refused(make_client):
    c = make_client(max_benchmark_runs=4)
    r = c.post("/benchmarks", json={"planners": ["rrt", "rrt-goal"], "scenarios": [SCENARIO], "seeds": 3})
    assert r.status_code == 422 and "HOPPER_MAX_BENCHMARK_RUNS" in r.json()["detail"]
    # runs x budget is the time the request holds a computing slot: bounded too (4 x 10 s > 30 s; 3 x 10 s fits)
    c = make_client(max_benchmark_seconds=30)
    r = c.post("/benchmarks", json={"planners": ["rrt", "rrt-goal"], "scenarios": [SCENARIO], "seeds": 2,
                                    "time_budget_ms": 10_000})
    assert r.status_code == 422 and "HOPPER_MAX_BENCHMARK_SECONDS" in r.json()["detail"] and "40 s" in r.json()["detail"]
    r = c.post("/benchmarks", json={"planners": ["rrt"], "scenarios": [SCENARIO], "seeds": 3, "time_budget_ms": 10_000})
    assert r.status_code == 503  # within both limits: refused only for want of a policy
    r = c.post("/benchmarks", json={"planners": ["rrt"], "scenarios": ["(9, 9) -> (1, 1)"]})
    assert r.status_code == 422
    r = c.post("/benchmarks", json={"planners": ["rrt"], "scenarios": [SCENARIO], "seeds": 1})
    assert r.status_code == 503 and "no policy" in r.json()["detail"]  # as POST /plan answers
    assert c.get("/benchmarks").json() == []  # nothing half-stored


def test_hopper_benchmark_lists_scenarios_and_runs_one(client, trained, db_url):
    run = lambda *a: CliRunner().invoke(cli, [str(x) for x in a], catch_exceptions=False)
    names = run("benchmark", "--list").output.splitlines()
    assert SCENARIO in names and len(names) == 4
    res = run("benchmark", "--db", db_url, "--planner", "rrt-goal", "--scenario", SCENARIO, "--seeds", "2", "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["n_runs"] == 2 and out["planners"][0]["planner"] == "rrt-goal"
    assert client.get(f"/benchmarks/{out['id']}").json()["runs"] == out["runs"]
