"""Issue 31's figures: the whole pipeline for each robot, in one store, through the `hopper` command a user runs.

    .venv/bin/python -m bench.robots [--robots paper,small] [--trials 50] [--keep DIR] [--publish]

Per robot: `hopper optimise --paper` (the paper's fixed points, mapped onto the robot by Froude number and
relative height), the table's feasible share and mean MCOT; `hopper train` (its Fig. 5 validation and its
verified funnels' c*); the paper's four scenarios mapped onto the robot, each planned by rrt-robust (seed 0) and
executed `--trials` times under pushes of sigma 0.3 (in the robot's own ellipse units). For a dynamically
similar robot (`small`) every dimensionless figure must equal the paper's: MCOT and the step counts directly,
energy over m g l0, c* and the Fig. 5 shares; the last table says how far each is from the paper's.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench._common import machine, markdown_table, publish

HOPPER = str(Path(sys.executable).parent / "hopper")


def hopper(*args, db: str) -> dict | list:
    out = subprocess.run([HOPPER, *args, "--db", db, "--json"], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def table_figures(path: Path, job_id: int) -> dict:
    """The table's feasible share and mean MCOT over the rows off the fixed points (V_k > 0), by plain SQL."""
    with sqlite3.connect(path) as c:
        n, feasible, mcot = c.execute("SELECT COUNT(*), SUM(feasible), AVG(CASE WHEN feasible THEN step_mcot END) "
                                      "FROM samples WHERE job_id = ? AND v_k > 0", (job_id,)).fetchone()
        rows = c.execute("SELECT f.xdot, f.y, s.ic_index, s.step_mcot, s.feasible FROM samples s JOIN fixed_points f "
                         "ON s.fixed_point_id = f.id WHERE s.job_id = ? ORDER BY f.xdot, f.y, s.ic_index",
                         (job_id,)).fetchall()
    return {"n": n, "feasible": feasible / n, "mean_mcot": mcot, "rows": rows}


def pipeline(name: str, db: str, path: Path, trials: int) -> dict:
    from workers.model.robot import PAPER, PRESETS, map_state
    from workers.reference_data import PAPER_SCENARIOS

    robot = PRESETS[name]
    t0 = time.perf_counter()
    job = hopper("optimise", "--robot", name, "--paper", "--workers", "2", db=db)["job"]
    table = table_figures(path, job["id"])
    trained = hopper("train", "--robot", name, db=db)
    fig5 = hopper("validate", "--robot", name, db=db)["results"]
    funnels = hopper("validate", "--robot", name, "--funnels", db=db)
    scenarios = []
    unit = robot.params.m * robot.params.g * robot.params.l0  # energy over m g l0: dimensionless
    for start, goal, _ in PAPER_SCENARIOS:
        s, g = map_state(start, PAPER, robot), map_state(goal, PAPER, robot)
        plan = hopper("plan", "--robot", name, "--from", f"{s[0]!r},{s[1]!r}", "--to", f"{g[0]!r},{g[1]!r}",
                      "--planner", "rrt-robust", "--seed", "0", db=db)
        row = {"start": start, "goal": goal, "found": plan["found"], "steps": plan["n_steps"],
               "energy": (plan.get("energy_j") or float("nan")) / unit}
        if plan["found"]:
            ex = hopper("execute", "--plan", str(plan["id"]), "--push-sigma", "0.3", "--trials", str(trials), db=db)
            row["success"] = ex["summary"]["success_rate"]
        scenarios.append(row)
    return {"robot": name, "table": table, "policy_id": trained.get("policy_id"), "fig5": fig5,
            "funnels": funnels, "scenarios": scenarios, "elapsed_s": time.perf_counter() - t0}


def c_stars(funnels) -> list[float]:
    rows = funnels.get("funnels", funnels.get("rows", [])) if isinstance(funnels, dict) else funnels
    return [float(r["c_star"]) for r in rows]


def report(results: list[dict], trials: int) -> str:
    out = [f"machine: {machine()}", ""]
    rows = []
    for r in results:
        t, cs = r["table"], c_stars(r["funnels"])
        rows.append((r["robot"], f"{t['n']}", f"{100 * t['feasible']:.1f} %", f"{t['mean_mcot']:.6f}",
                     f"{min(cs):.3f} / {sum(cs) / len(cs):.3f}" if cs else "-", f"{r['elapsed_s']:.0f} s"))
    out += ["## The table, the funnels", "",
            markdown_table(("robot", "rows off the fixed points", "feasible", "mean MCOT", "c* min / mean",
                            "pipeline time"), rows), ""]
    rows = []
    for r in results:
        for v in r["fig5"]:
            rows.append((r["robot"], f"({v['fixed_point'][0]:.4g}, {v['fixed_point'][1]:.4g})",
                         f"{100 * v['below_0_1']:.1f} %", f"{100 * v['below_0_3']:.1f} %", f"{v['max_v_next']:.3f}",
                         f"{v['n_increasing']}"))
    out += ["## The policy's Fig. 5 (V after one step from the 11 x 41 grid)", "",
            markdown_table(("robot", "fixed point", "V < 0.1", "V < 0.3", "largest V", "V rising later"), rows), ""]
    rows = []
    for r in results:
        for s in r["scenarios"]:
            rows.append((r["robot"], f"{tuple(s['start'])} -> {tuple(s['goal'])}", s["steps"] if s["found"] else "-",
                         f"{s['energy']:.4f}" if s["found"] else "-",
                         f"{100 * s['success']:.1f} %" if "success" in s else "-"))
    out += [f"## The paper's four scenarios (paper units; mapped onto each robot), rrt-robust seed 0, {trials} trials "
            "under pushes of sigma 0.3", "",
            markdown_table(("robot", "scenario", "steps", "energy / (m g l0)", "success"), rows), ""]
    if len(results) > 1:
        a = results[0]
        rows = []
        for b in results[1:]:
            ra, rb = a["table"]["rows"], b["table"]["rows"]
            both = [(x[3], y[3]) for x, y in zip(ra, rb) if x[3] is not None and y[3] is not None]
            mcot = max((abs(x - y) / abs(x) for x, y in both), default=float("nan"))
            feas = sum(bool(x[4]) != bool(y[4]) for x, y in zip(ra, rb))
            ca, cb = c_stars(a["funnels"]), c_stars(b["funnels"])
            steps = sum(x["steps"] != y["steps"] for x, y in zip(a["scenarios"], b["scenarios"]))
            energy = max((abs(x["energy"] - y["energy"]) / x["energy"] for x, y in zip(a["scenarios"], b["scenarios"])
                          if x["found"] and y["found"]), default=float("nan"))
            f5 = max(max(abs(x["below_0_1"] - y["below_0_1"]), abs(x["below_0_3"] - y["below_0_3"]))
                     for x, y in zip(a["fig5"], b["fig5"]))
            rows.append((b["robot"], f"{len(both)} rows: {mcot:.1e}", f"{feas}",
                         f"{max((abs(x - y) for x, y in zip(ca, cb)), default=float('nan')):.3g}",
                         f"{100 * f5:.1f} pp", f"{steps} of {len(a['scenarios'])}", f"{energy:.1e}"))
        out += [f"## Dynamic similarity: each robot against {a['robot']}", "",
                markdown_table(("robot", "MCOT, largest relative difference", "feasibility differs",
                                "c*, largest difference", "Fig. 5 shares, largest difference",
                                "plans with other step counts", "energy / (m g l0), largest relative difference"),
                               rows), ""]
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", default="paper,small")
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--keep", help="keep the store in this folder (default: a temporary one)")
    ap.add_argument("--publish", action="store_true", help="write the output into docs/results/robots.md")
    args = ap.parse_args()
    folder = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-robots-"))
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "robots.db"
    path.unlink(missing_ok=True)
    db = f"sqlite:///{path}"
    subprocess.run([HOPPER, "db", "upgrade", "--db", db], check=True, capture_output=True)
    results = []
    for name in args.robots.split(","):
        if name != "paper":
            subprocess.run([HOPPER, "robots", "add", "--preset", name, "--db", db], check=True, capture_output=True)
        print(f"{name}: optimise, train, funnels, four scenarios ...", file=sys.stderr, flush=True)
        results.append(pipeline(name, db, path, args.trials))
    text = report(results, args.trials)
    if args.publish:
        publish(text, "docs/results/robots.md", "Robots")
    else:
        print(text)


if __name__ == "__main__":
    main()
