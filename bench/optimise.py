"""Benchmark of the main job: the paper grid beside the paper's figures, and a dense run.

    .venv/bin/python bench/optimise.py [--repeat 3] [--keep DIR]

Each run is `hopper optimise ...` as a user types it, timed from process start to exit
(Ray start, limit cycles, solves, database writes), on a fresh SQLite file.
Targets (issue 3): paper grid >= 99 % feasible off the fixed point, MCOT <= paper + 0.5 %
on >= 90 % of rows both solved, <= 5 s solver time, <= 30 s end to end; dense run
(40 fixed points x 105) <= 120 s end to end.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench._common import machine, markdown_table  # noqa: E402

HOPPER = str(Path(sys.executable).parent / "hopper")
DENSE = "1:7:8,1.2:1.8:5"  # 8 velocities x 5 heights = 40 fixed points
# 7 levels x 15 angles = 105 per fixed point, the levels evenly spaced in sqrt(V) (radius), so
# that the table also covers the inside of the ROA where a policy's further steps go.
DENSE_LEVELS = "0,0.01,0.04,0.16,0.36,0.64,1"
DENSE_ARGS = ["--fixed-grid", DENSE, "--grid", "7x15", "--levels", DENSE_LEVELS]


def run_job(args: list[str], db: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run([HOPPER, "optimise", *args, "--db", f"sqlite:///{db}", "--json"], capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"hopper optimise failed:\n{proc.stderr}")
    return wall, json.loads(proc.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each job (medians are reported)")
    ap.add_argument("--keep", type=Path, help="keep the databases in this folder (paper.db, dense.db)")
    args = ap.parse_args()

    from db.store import Store
    from workers.reference_data import PAPER_SECONDS
    from workers.reference_data.compare import compare_with_paper

    folder = args.keep or Path(tempfile.mkdtemp(prefix="hopper-bench-"))
    folder.mkdir(parents=True, exist_ok=True)
    results = {}
    for name, job_args in (("paper", ["--paper"]), ("dense", DENSE_ARGS)):
        walls, solver, job_walls = [], [], []
        for k in range(args.repeat):
            db = folder / (f"{name}.db" if k == args.repeat - 1 else f"{name}-{k}.db")
            db.unlink(missing_ok=True)
            wall, out = run_job(job_args, db)
            walls.append(wall)
            job_walls.append(out["elapsed"])
            solver.append(sum(fp["solve_time"] for fp in out["fixed_points"]))
            if k != args.repeat - 1:
                db.unlink(missing_ok=True)
        store = Store(f"sqlite:///{db}")
        rows = list(store.export_rows(job_id=out["job_id"]))
        off = [r for r in rows if (r.level or 0) > 0]
        results[name] = {
            "n": len(rows), "fixed_points": len(out["fixed_points"]),
            "feasible_off": sum(r.feasible for r in off) / len(off),
            "wall": statistics.median(walls), "walls": walls, "job_wall": statistics.median(job_walls),
            "solver": statistics.median(solver), "rows": rows,
        }
    paper = results["paper"]
    cmp = compare_with_paper(paper["rows"])
    # every row stored as feasible, re-simulated with the accurate reference path
    import numpy as np

    from workers.model import OrbitalLyapunov, apex_map

    feas = [r for r in paper["rows"] if r.feasible and (r.level or 0) > 0]
    ref = apex_map(np.array([[r.xdot, r.y] for r in feas]),
                   np.array([[r.theta, r.p_c, r.p_r] for r in feas]), method="reference")
    v_ref = OrbitalLyapunov().value(ref.next_states, np.array([[r.fixed_xdot, r.fixed_y] for r in feas]))
    bound = 0.1 * np.array([r.v_k for r in feas])
    holds = int(np.sum(ref.ok & (v_ref <= bound * 1.001)))
    worst = float(np.max(v_ref / bound))
    print(f"machine: {machine()}\n")
    print(f"## paper grid: `hopper optimise --paper` (median of {args.repeat})\n")
    print(markdown_table(("figure", "ours", "paper", "target"), [
        ("initial conditions", paper["n"], 735, ""),
        ("feasible off the fixed point", f"{100 * cmp['feasible_off_fixed_point']:.1f} % of {cmp['off_fixed_point']}",
         f"{100 * cmp['paper_feasible_off_fixed_point']:.1f} %", ">= 99 %"),
        ("MCOT <= paper + 0.5 % (rows both solved)", f"{100 * cmp['mcot_within_0p5pct']:.1f} % of {cmp['both_solved']}",
         "", ">= 90 %"),
        ("feasible rows re-simulated with the reference path: decay holds (0.1 %)",
         f"{holds} of {len(feas)} (largest V_k+1 / bound {worst:.6f})", "", "all"),
        ("MCOT ratio ours / paper: median (largest)", f"{cmp['mcot_ratio_median']:.3f} ({cmp['mcot_ratio_max']:.3f})", "1", ""),
        ("solver seconds (summed over workers)", f"{paper['solver']:.2f}", f"{PAPER_SECONDS:,.0f}", "<= 5"),
        ("job wall seconds (inside the process)", f"{paper['job_wall']:.2f}", "", ""),
        ("end-to-end seconds (process start to exit)", f"{paper['wall']:.2f}", "", "<= 30"),
    ]))
    dense = results["dense"]
    print(f"\n## dense: `hopper optimise {' '.join(DENSE_ARGS)}` (median of {args.repeat})\n")
    print(markdown_table(("figure", "ours", "target"), [
        ("fixed points x initial conditions", f"{dense['fixed_points']} x 105 = {dense['n']}", ">= 40 x 105"),
        ("feasible off the fixed point", f"{100 * dense['feasible_off']:.1f} %", ""),
        ("solver seconds (summed over workers)", f"{dense['solver']:.2f}", ""),
        ("end-to-end seconds (process start to exit)", f"{dense['wall']:.2f}", "<= 120"),
    ]))
    print(f"\nall end-to-end runs (s): paper {[round(w, 1) for w in paper['walls']]}, "
          f"dense {[round(w, 1) for w in dense['walls']]}")
    if args.keep:
        print(f"databases kept in {folder}")


if __name__ == "__main__":
    main()
