"""The solver per initial condition, today's ("legacy") and the new one ("neighbour") side by side in one run.

    .venv/bin/python -m bench.solver [--repeat 3] [--box-fixed 12] [--tables paper,dense,box] [--publish]
    .venv/bin/python -m bench.solver --against ungated [--tables box --box-fixed 60 --repeat 1]

Each table is solved in-process as the optimisation job's Ray tasks solve it (workers/fanout.py: chunks of the
job's chunk_size initial conditions of one fixed point, `solve_initial_conditions` on each), once by each solver,
`--repeat` times alternately. Tables: the paper grid (7 fixed points x 5 levels x 21 angles), the dense table
(40 x 105: bench/optimise.py's DENSE_ARGS) and a sample of the whole box (`--box-fixed` fixed points drawn evenly
from bench/scale.py's 600 x 451, all 451 initial conditions of each). Figures per initial condition (all rows,
the fixed points' own included, as the issue counts them): solver time (solve_time summed over the rows, median
of the repeats), SLSQP iterations, trajectories simulated, starts tried; the feasible share; and the largest
MCOT difference new - old over the rows both solve (the invariant: <= 1e-6), the rows dearer and cheaper by more
than 1e-6, and the rows only one of them solves. Target (issue 33): paper grid <= 0.5 ms per initial condition (1.43 ms before).

--against ungated: the neighbour solver beside itself without the search's gate on the restarts (GATE_AFTER
unreachable: every start, then the search, as before the gate): the gate must keep every feasible row and its MCOT.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

from bench._common import machine, markdown_table, publish

SOLVERS = ("legacy", "neighbour")
#: --against ungated: the solver without the gate (a name here, the neighbour solver with GATE_AFTER unreachable).
UNGATED = "ungated"
#: The dense table of bench/optimise.py (DENSE_ARGS: --fixed-grid 1:7:8,1.2:1.8:5 --grid 7x15 --levels ...).
DENSE_FIXED = ((1.0, 7.0, 8), (1.2, 1.8, 5))
DENSE_LEVELS = (0, 0.01, 0.04, 0.16, 0.36, 0.64, 1)
#: The whole box of bench/scale.py (270k: --fixed-grid 1:7:100,1.2:1.8:6 --grid 11x41).
BOX_FIXED = ((1.0, 7.0, 100), (1.2, 1.8, 6))


def _grid(spec) -> list[tuple[float, float]]:
    (x0, x1, nx), (y0, y1, ny) = spec
    return [(float(a), float(b)) for a in np.linspace(x0, x1, nx) for b in np.linspace(y0, y1, ny)]


def table_specs(box_fixed: int) -> dict:
    from workers.jobspec import build_optimise_spec
    from workers.model.lyapunov import evenly_spaced_levels
    from workers.sampler import GridSampler

    box = _grid(BOX_FIXED)
    pick = np.linspace(0, len(box) - 1, box_fixed).round().astype(int)
    return {
        "paper": build_optimise_spec(sampler=GridSampler(evenly_spaced_levels(5, 1.0), 21), paper=True),
        "dense": build_optimise_spec(sampler=GridSampler(DENSE_LEVELS, 15), fixed_points=_grid(DENSE_FIXED)),
        "box": build_optimise_spec(sampler=GridSampler(evenly_spaced_levels(11, 1.0), 41),
                                   fixed_points=[box[i] for i in pick]),
    }


def solve_table(spec, solver: str, cycles: dict) -> tuple[list, float]:
    """Every row of the job, solved chunk by chunk as its tasks would; (rows, wall seconds)."""
    from workers.trajopt import solver as solver_module

    settings = dataclasses.replace(spec.optimise_settings, solver="neighbour" if solver == UNGATED else solver)
    gate_after = solver_module.GATE_AFTER
    if solver == UNGATED:
        solver_module.GATE_AFTER = 10 ** 9  # never reached: every start, then the search
    try:
        return _solve_chunks(spec, settings, cycles)
    finally:
        solver_module.GATE_AFTER = gate_after


def _solve_chunks(spec, settings, cycles) -> tuple[list, float]:
    from workers.trajopt import solve_initial_conditions

    rows, t0 = [], time.perf_counter()
    for fp in spec.fixed_points:
        ic = spec.initial_conditions(fp)
        for start in range(0, len(ic), spec.chunk_size):
            idx = list(range(start, min(start + spec.chunk_size, len(ic))))
            rows += solve_initial_conditions(fp, cycles[fp], ic.states[idx], settings, idx, ic.ic_level[idx],
                                             ic.angle_index[idx])
    return rows, time.perf_counter() - t0


def compare(old: list, new: list) -> dict:
    both = [(a, b) for a, b in zip(old, new) if a.feasible and b.feasible]
    diff = [b.step_mcot - a.step_mcot for a, b in both]
    return {"max_diff": max(diff) if diff else float("nan"), "min_diff": min(diff) if diff else float("nan"),
            "dearer": sum(d > 1e-6 for d in diff), "cheaper": sum(d < -1e-6 for d in diff),
            "only_old": sum(a.feasible and not b.feasible for a, b in zip(old, new)),
            "only_new": sum(b.feasible and not a.feasible for a, b in zip(old, new))}


def run(names: list[str], repeat: int, box_fixed: int, against: str = "legacy") -> str:
    from workers.fanout import limit_cycle_task

    solvers = (against, "neighbour")
    old = against
    specs = table_specs(box_fixed)
    lines = [f"machine: {machine()}", ""]
    table = []
    for name in names:
        spec = specs[name]
        cycles = {fp: limit_cycle_task(fp, spec.settings["params"])["theta_star"] for fp in spec.fixed_points}
        if not table:  # warm-up: the kernels loaded, the first calls' costs paid outside the timed runs
            for s in solvers:
                solve_table(dataclasses.replace(spec, fixed_points=spec.fixed_points[:1]), s, cycles)
        times = {s: [] for s in solvers}
        rows = {}
        for _ in range(repeat):
            for s in solvers:  # alternately, so that the machine's load falls on both alike
                rows[s], _ = solve_table(spec, s, cycles)
                times[s].append(sum(r.solve_time for r in rows[s]) / len(rows[s]))
        c = compare(rows[old], rows["neighbour"])
        for s in solvers:
            r = rows[s]
            table.append((name, s, f"{len(spec.fixed_points)} x {spec.sampler.count}",
                          f"{1e3 * statistics.median(times[s]):.3f} ({', '.join(f'{1e3 * t:.3f}' for t in times[s])})",
                          f"{np.mean([x.nit for x in r]):.2f}", f"{np.mean([x.nfev for x in r]):.1f}",
                          f"{np.mean([x.starts for x in r]):.2f}", f"{100 * np.mean([x.feasible for x in r]):.2f} %",
                          "" if s == old else f"{c['max_diff']:.2e}",
                          "" if s == old else f"{c['dearer']} / {c['cheaper']}",
                          "" if s == old else f"{c['only_old']} / {c['only_new']}"))
        ratio = statistics.median(times[old]) / statistics.median(times["neighbour"])
        lines.append(f"{name}: {old} / neighbour solver time per initial condition {ratio:.2f}x")
    lines += ["", markdown_table(("table", "solver", "fixed points x ICs", "solver ms per IC: median (runs)",
                                  "SLSQP iterations per IC", "trajectories per IC", "starts per IC", "feasible",
                                  "largest MCOT new - old (rows both solve)", "rows dearer / cheaper by > 1e-6",
                                  "rows only old / only new solves"),
                                 table)]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=3, help="runs of each solver on each table (medians reported)")
    ap.add_argument("--box-fixed", type=int, default=12, help="fixed points of the whole box's sample")
    ap.add_argument("--tables", default="paper,dense,box", help="which tables, comma-separated")
    ap.add_argument("--against", choices=("legacy", UNGATED), default="legacy",
                    help="the solver beside the neighbour solver: legacy, or itself without the restarts' gate")
    ap.add_argument("--publish", action="store_true", help="write the output into docs/results/solver.md")
    args = ap.parse_args()
    if args.publish and args.against != "legacy":
        raise SystemExit("--publish writes the legacy comparison (docs/results/solver.md): print the ungated one")
    text = run([t for t in args.tables.split(",") if t], args.repeat, args.box_fixed, args.against)
    if args.publish:
        publish(text, "docs/results/solver.md", "The solver per initial condition: legacy and neighbour")
    else:
        print(text)


if __name__ == "__main__":
    main()
