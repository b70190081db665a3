"""Coverage of the main job over the whole planning box: is every initial condition that has a
feasible control found feasible?

    .venv/bin/python -m bench.coverage [--keep DIR] [--search-all] [--processes 2]

1. `hopper optimise --fixed-grid 1:7:7,1.2:1.8:5` (35 fixed points over xdot in [1, 7], y in
   [1.2, 1.8], the 5 x 21 grid each) with the default foot-angle bounds (-0.5, 1) rad, and again
   with --theta-bounds 0,1 (the foot never behind the mass).
2. For every initial condition the default job left infeasible (both jobs with --search-all), a
   dense search with the accurate reference model, independent of the job's own search: 512
   scrambled Sobol controls over the job's bounds and 512 controls in the band just past the
   touchdown angle (|theta| in [acos(y_k / l0), +0.2], where steps from a low apex live), each
   simulated with solve_ivp. Target: 0 initial conditions that this search solves and the job did not.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from bench._common import machine, markdown_table

HOPPER = str(Path(sys.executable).parent / "hopper")
BOX = "1:7:7,1.2:1.8:5"
SOBOL, BAND = 512, 512


def run(db: Path, extra: list[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run([HOPPER, "optimise", "--fixed-grid", BOX, "--db", f"sqlite:///{db}", "--json", *extra],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr)
    return time.perf_counter() - t0


def search_controls(y_k: float, theta: tuple[float, float], force: tuple[float, float], seed: int) -> np.ndarray:
    """The independent dense search: Sobol over the bounds, and a grid over the touchdown band."""
    from scipy.stats import qmc

    lo = np.array([theta[0], force[0], force[0]])
    hi = np.array([theta[1], force[1], force[1]])
    sob = qmc.scale(qmc.Sobol(d=3, scramble=True, seed=seed).random(SOBOL), lo, hi)
    td = math.acos(min(y_k, 1.0))  # l0 = 1
    angles = np.concatenate([td + np.linspace(1e-4, 0.2, 8), -(td + np.linspace(1e-4, 0.2, 8))])
    angles = angles[(angles >= theta[0]) & (angles <= theta[1])]
    forces = force[0] + (force[1] - force[0]) * np.array([0.0, 0.01, 0.03, 0.06, 0.1, 0.2, 0.4, 1.0])
    band = np.array(np.meshgrid(angles, forces, forces, indexing="ij")).reshape(3, -1).T
    return np.vstack([sob, band])


def dense_search(task) -> tuple:
    """(key, best V_k+1/V_k, control) over the search controls, with the reference model."""
    from workers.model import OrbitalLyapunov, apex_map

    key, fp, xk, v_k, theta, force = task
    u = search_controls(xk[1], theta, force, seed=int(key[2]))
    b = apex_map(np.tile(xk, (len(u), 1)), u, method="reference")
    ok = b.ok & (b.distance > 0)
    ratio = np.where(ok, OrbitalLyapunov().value(b.next_states, np.asarray(fp)) / v_k, np.inf)
    j = int(np.argmin(ratio))
    return key, float(ratio[j]), u[j].tolist(), len(u)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--keep", type=Path)
    ap.add_argument("--search-all", action="store_true", help="also search the theta >= 0 job's infeasible rows")
    ap.add_argument("--processes", type=int, default=2)
    args = ap.parse_args()
    from db.store import Store

    folder = args.keep or Path(tempfile.mkdtemp(prefix="hopper-coverage-"))
    folder.mkdir(parents=True, exist_ok=True)
    jobs = {"theta in [-0.5, 1] (default)": (folder / "default.db", []),
            "theta in [0, 1]": (folder / "theta0.db", ["--theta-bounds", "0,1"])}
    results = {}
    for name, (db, extra) in jobs.items():
        db.unlink(missing_ok=True)
        wall = run(db, extra)
        store = Store(f"sqlite:///{db}")
        job = store.jobs.list(limit=1)[0]
        rows = list(store.samples.export(job_id=job.id))
        store.close()
        results[name] = {"wall": wall, "rows": rows, "bounds": job.parameters["settings"]["bounds"]}
    t0 = time.perf_counter()
    searched = {}
    for name, res in results.items():
        if name.endswith("(default)") or args.search_all:
            b = res["bounds"]
            tasks = [((name, (r.fixed_xdot, r.fixed_y), r.ic_index), (r.fixed_xdot, r.fixed_y), np.array([r.xdot, r.y]),
                      r.v_k, tuple(b["theta"]), tuple(b["p_c"])) for r in res["rows"] if not r.feasible]
            with Pool(args.processes) as pool:
                for key, ratio, u, n in pool.imap_unordered(dense_search, tasks):
                    searched[key] = (ratio, u, n)
    search_s = time.perf_counter() - t0
    print(f"machine: {machine()}\n")
    print(f"## `hopper optimise --fixed-grid {BOX}`: 35 fixed points x 105 initial conditions, 2940 off the fixed "
          "points\n")
    summary = []
    for name, res in results.items():
        off = [r for r in res["rows"] if (r.level or 0) > 0]
        bad = [r for r in off if not r.feasible]
        s = [searched[(name, (r.fixed_xdot, r.fixed_y), r.ic_index)] for r in bad
             if (name, (r.fixed_xdot, r.fixed_y), r.ic_index) in searched]
        found = sum(ratio <= 0.1 for ratio, _, _ in s)
        summary.append((name, f"{100 * (1 - len(bad) / len(off)):.2f} %", len(bad),
                        f"{found} of {len(s)}" if s else "not searched", f"{res['wall']:.1f}"))
    print(markdown_table(("foot-angle bounds", "feasible off the fixed points", "infeasible",
                          "of which the reference search found a control", "job seconds, end to end"), summary))
    n_controls = next(iter(searched.values()))[2] if searched else 0
    print(f"\n(the reference search: {n_controls} controls per initial condition, solve_ivp DOP853; {search_s:.0f} s "
          f"on {args.processes} processes)\n")
    for name, res in results.items():
        per = defaultdict(lambda: [0, 0, 0, 0])
        for r in res["rows"]:
            if (r.level or 0) == 0:
                continue
            k = per[(r.fixed_xdot, r.fixed_y)]
            k[0] += 1
            k[1] += r.feasible
            if not r.feasible:
                k[2] += 1
                hit = searched.get((name, (r.fixed_xdot, r.fixed_y), r.ic_index))
                k[3] += bool(hit and hit[0] <= 0.1)
        rows = [(f"({fp[0]:g}, {fp[1]:g})", f"{100 * k[1] / k[0]:.1f} %", k[2],
                 (k[3] if (name.endswith("(default)") or args.search_all) else "-"))
                for fp, k in sorted(per.items()) if k[2]]
        clean = sum(1 for k in per.values() if not k[2])
        print(f"### {name}: the fixed points with an infeasible initial condition ({clean} of {len(per)} have none)\n")
        print(markdown_table(("fixed point", "feasible", "unsolved", "of which the search found a control"), rows))
        print()
    missed = sum(1 for (name, _, _), (ratio, _, _) in searched.items() if ratio <= 0.1)
    print(f"target: initial conditions the search solves and the job did not: {missed} (target 0): "
          f"{'met' if missed == 0 else 'NOT met'}")
    lows = [r for r in results["theta in [-0.5, 1] (default)"]["rows"] if not r.feasible]
    if lows:
        print(f"the default job's infeasible initial conditions: apex y_k in [{min(r.y for r in lows):.3f}, "
              f"{max(r.y for r in lows):.3f}] m, fixed points at y = {sorted({r.fixed_y for r in lows})}")


if __name__ == "__main__":
    main()
