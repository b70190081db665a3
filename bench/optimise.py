"""Benchmark of the main job: the paper grid beside the paper's figures (exact and finite-difference
gradients side by side), the paper's force structure at two force bounds, and a dense run.

    .venv/bin/python -m bench.optimise [--repeat 3] [--keep DIR]

Each run is `hopper optimise ...` as a user types it, timed from process start to exit (Ray start,
limit cycles, solves, database writes), on a fresh SQLite file. Targets (issues 3 and 10): paper grid
100 % feasible off the fixed point, every feasible row re-simulated with the reference path within
its decay bound, solver time summed over workers <= 2.0 s, <= 30 s end to end; dense run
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

import numpy as np

from bench._common import machine, markdown_table

HOPPER = str(Path(sys.executable).parent / "hopper")
DENSE = "1:7:8,1.2:1.8:5"  # 8 velocities x 5 heights = 40 fixed points
# 7 levels x 15 angles = 105 per fixed point, the levels evenly spaced in sqrt(V) (radius), so
# that the table also covers the inside of the ROA where a policy's further steps go.
DENSE_LEVELS = "0,0.01,0.04,0.16,0.36,0.64,1"
DENSE_ARGS = ["--fixed-grid", DENSE, "--grid", "7x15", "--levels", DENSE_LEVELS]
#: A force below this (N) counts as not used.
UNUSED_FORCE = 100.0


def run_job(args: list[str], db: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run([HOPPER, "optimise", *args, "--db", f"sqlite:///{db}", "--json"], capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"hopper optimise failed:\n{proc.stderr}")
    return wall, json.loads(proc.stdout)


def repeated(name: str, args: list[str], repeat: int, folder: Path) -> dict:
    """Run a job `repeat` times; medians of the times, and the rows of the last run."""
    from db.store import Store

    walls, solver, job_walls = [], [], []
    for k in range(repeat):
        db = folder / f"{name}.db"
        db.unlink(missing_ok=True)
        wall, out = run_job(args, db)
        walls.append(wall)
        job_walls.append(out["elapsed"])
        solver.append(sum(fp["solve_time"] for fp in out["fixed_points"]))
    store = Store(f"sqlite:///{db}")
    rows = list(store.samples.export(job_id=out["job_id"]))
    store.close()
    off = [r for r in rows if (r.level or 0) > 0]
    return {"n": len(rows), "fixed_points": len(out["fixed_points"]), "rows": rows, "off": off,
            "feasible_off": sum(r.feasible for r in off) / len(off), "wall": statistics.median(walls), "walls": walls,
            "job_wall": statistics.median(job_walls), "solver": statistics.median(solver), "solvers": solver,
            "nit": float(np.mean([r.nit for r in off])), "nfev": float(np.mean([r.nfev for r in off]))}


def reference_check(rows) -> tuple[int, int, float]:
    """Every row stored as feasible, re-simulated with the accurate reference path: (holding, rows, worst ratio)."""
    from workers.model import OrbitalLyapunov, apex_map

    feas = [r for r in rows if r.feasible and (r.level or 0) > 0]
    ref = apex_map(np.array([[r.xdot, r.y] for r in feas]), np.array([[r.theta, r.p_c, r.p_r] for r in feas]),
                   method="reference")
    v_ref = OrbitalLyapunov().value(ref.next_states, np.array([[r.fixed_xdot, r.fixed_y] for r in feas]))
    bound = 0.1 * np.array([r.v_k for r in feas])
    return int(np.sum(ref.ok & (v_ref <= bound * 1.001))), len(feas), float(np.max(v_ref / bound))


def force_structure(rows, max_force: float) -> dict:
    """Does the optimum brake with P_c and push with P_r, as the paper's Fig. 6/7 reasoning has it?"""
    from workers.model import DEFAULT_PARAMS

    p = DEFAULT_PARAMS
    feas = [r for r in rows if r.feasible and (r.level or 0) > 0]
    at_bound = np.mean([max(r.p_c, r.p_r) >= max_force * (1 - 1e-3) for r in feas])
    # the step must add energy when x_k's apex energy is below the cycle's: then P_c is not needed
    e = lambda xd, y: 0.5 * p.m * xd ** 2 + p.m * p.g * y  # noqa: E731
    unneeded = [(r.p_c if e(r.xdot, r.y) < e(r.fixed_xdot, r.fixed_y) else r.p_r) for r in feas]
    return {"at_bound": float(at_bound), "unneeded_below": float(np.mean(np.array(unneeded) < UNUSED_FORCE)),
            "n": len(feas)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each timed job (medians are reported)")
    ap.add_argument("--keep", type=Path, help="keep the databases in this folder")
    args = ap.parse_args()

    from workers.reference_data import PAPER_SECONDS
    from workers.reference_data.compare import compare_with_paper

    folder = args.keep or Path(tempfile.mkdtemp(prefix="hopper-bench-"))
    folder.mkdir(parents=True, exist_ok=True)
    runs = {
        "paper": repeated("paper", ["--paper"], args.repeat, folder),
        "paper-fd": repeated("paper-fd", ["--paper", "--gradients", "fd"], args.repeat, folder),
        "paper-3kN": repeated("paper-3kN", ["--paper", "--max-force", "3000"], 1, folder),
        "dense": repeated("dense", DENSE_ARGS, args.repeat, folder),
    }
    print(f"machine: {machine()}\n")
    print(f"## paper grid: `hopper optimise --paper` (exact gradients, the default) and `--gradients fd` "
          f"(median of {args.repeat})\n")
    table = []
    cmp = {k: compare_with_paper(runs[k]["rows"]) for k in ("paper", "paper-fd")}
    checks = {k: reference_check(runs[k]["rows"]) for k in ("paper", "paper-fd")}
    exact_mcot = {(r.fixed_xdot, r.fixed_y, r.ic_index): r.step_mcot for r in runs["paper"]["rows"] if r.feasible}
    fd_ratio = np.array([exact_mcot[(r.fixed_xdot, r.fixed_y, r.ic_index)] / r.step_mcot for r in runs["paper-fd"]["off"]
                         if r.feasible and (r.fixed_xdot, r.fixed_y, r.ic_index) in exact_mcot])
    row = lambda label, f: table.append((label, f("paper"), f("paper-fd")))  # noqa: E731
    row("feasible off the fixed point (paper 88.6 %)",
        lambda k: f"{100 * cmp[k]['feasible_off_fixed_point']:.1f} % of {cmp[k]['off_fixed_point']}")
    row("feasible rows re-simulated with the reference path: decay holds (0.1 %)",
        lambda k: f"{checks[k][0]} of {checks[k][1]} (largest V_k+1 / bound {checks[k][2]:.6f})")
    row("MCOT <= paper + 0.5 % (rows both solved)",
        lambda k: f"{100 * cmp[k]['mcot_within_0p5pct']:.1f} % of {cmp[k]['both_solved']}")
    row("MCOT ratio ours / paper: median (largest)",
        lambda k: f"{cmp[k]['mcot_ratio_median']:.3f} ({cmp[k]['mcot_ratio_max']:.3f})")
    row("SLSQP iterations per initial condition (mean)", lambda k: f"{runs[k]['nit']:.1f}")
    row("trajectories simulated per initial condition (mean)", lambda k: f"{runs[k]['nfev']:.0f}")
    row(f"solver seconds, summed over workers (target <= 2.0; paper {PAPER_SECONDS:,.0f})",
        lambda k: f"{runs[k]['solver']:.2f} (runs {', '.join(f'{v:.2f}' for v in runs[k]['solvers'])})")
    row("job wall seconds (inside the process)", lambda k: f"{runs[k]['job_wall']:.2f}")
    row("end-to-end seconds, process start to exit (target <= 30)", lambda k: f"{runs[k]['wall']:.2f}")
    print(markdown_table(("figure", "exact gradients", "finite differences"), table))
    print(f"\nMCOT exact / fd on the same rows: median {np.median(fd_ratio):.9f}, largest {fd_ratio.max():.9f}, "
          f"share <= 1 + 1e-6: {100 * np.mean(fd_ratio <= 1 + 1e-6):.1f} % of {len(fd_ratio)}")

    print("\n## the paper's force structure: `hopper optimise --paper --max-force F`\n")
    fs = []
    for key, force in (("paper", 10000.0), ("paper-3kN", 3000.0)):
        c = compare_with_paper(runs[key]["rows"])
        st = force_structure(runs[key]["rows"], force)
        fs.append((f"{force / 1000:g} kN", f"{100 * c['feasible_off_fixed_point']:.1f} %",
                   f"{c['mcot_ratio_median']:.3f} ({c['mcot_ratio_max']:.3f})", f"{100 * st['at_bound']:.1f} %",
                   f"{100 * st['unneeded_below']:.1f} %"))
    print(markdown_table(("max force", "feasible off the fixed point", "MCOT ours / paper: median (largest)",
                          "rows with a force at its bound", f"rows whose unneeded force stays < {UNUSED_FORCE:g} N"),
                         fs))
    print("\n(the unneeded force: P_c when the step must add energy, P_r when it must remove it; the paper's "
          "table never exceeds 2.8 kN)")
    dense = runs["dense"]
    print(f"\n## dense: `hopper optimise {' '.join(DENSE_ARGS)}` (median of {args.repeat})\n")
    print(markdown_table(("figure", "ours", "target"), [
        ("fixed points x initial conditions", f"{dense['fixed_points']} x 105 = {dense['n']}", ">= 40 x 105"),
        ("feasible off the fixed point", f"{100 * dense['feasible_off']:.1f} %", ""),
        ("solver seconds (summed over workers)", f"{dense['solver']:.2f}", ""),
        ("end-to-end seconds (process start to exit)", f"{dense['wall']:.2f}", "<= 120"),
    ]))
    print("\nall end-to-end runs (s): " + ", ".join(f"{k} {[round(w, 1) for w in v['walls']]}" for k, v in runs.items()))
    if args.keep:
        print(f"databases kept in {folder}")


if __name__ == "__main__":
    main()
