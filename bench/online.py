"""The online controller (issue 17) beside the policy's: success against pushes, the share of trials a
push throws out of the valid states, and the time of a control per step.

    .venv/bin/python -m bench.online --db URL [--plans 10] [--trials 50] [--sigmas 0,0.3,0.5]
                                     [--controllers feedback,online] [--processes 2] [--plant reference]

The store at URL holds the policy (bench/policy.py's dense one). The paper's four scenarios (or --pairs seeded
random start/goal pairs across the box, --pair-seed) x --plans rrt-robust plans (seeds 0..plans-1) x --trials seeded trials per sigma and controller, on the plant.
"Of those kept in" counts only the trials no push threw out of the valid states (below l0 or out of
the box: no controller can undo that). Targets (issue 17): online >= 99.5 % at sigma 0.3; at 0.5,
>= 99.5 % of the trials kept in; solve time p99 <= 20 ms per step.
"""

from __future__ import annotations

import argparse
import statistics
import time
from multiprocessing import Pool

import numpy as np

from bench._common import (add_pair_arguments, composition, describe, machine, markdown_table, open_store,
                           plans_for, policy, scenarios)


def unit(task):
    """One plan x sigma x controller: (key, successes, kept in, their successes, trials, solve ms per step)."""
    from service.planning.controllers import make_controller
    from service.planning.execution import Executor, Plant
    from service.planning.planners import PlannerConfig

    key, start, goal, seed, plan, controller, (sigma, mf, kf, lf), trials, plant, clearance = task
    ex = Executor(make_controller(controller, policy(), goal,
                                  planner_config=PlannerConfig(planner="rrt-robust", clearance=clearance)),
                  plan, start, goal, plant=Plant(plant, mf, kf, lf), push_sigma=sigma)
    _, results = ex.run(trials, seed=seed)
    truth = np.array([mf, kf, lf])
    errors = [float(np.max(np.abs(np.array(list(r.estimate.values())) - truth))) for r in results if r.estimate]
    kept = [r for r in results if not r.reason.startswith("pushed")]
    ms = [s.solve_ms for r in results for s in r.records]
    fallbacks = sum(bool(s.fallback) for r in results for s in r.records)
    return key, sum(r.success for r in results), len(kept), sum(r.success for r in kept), trials, ms, fallbacks, errors


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True)
    ap.add_argument("--plans", type=int, default=10)
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--sigmas", default="0,0.3,0.5")
    ap.add_argument("--controllers", default="feedback,online")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--plant", choices=("reference", "fast"), default="reference")
    ap.add_argument("--model-errors", default="", help="e.g. m1.2,k0.8,l0.95: each a plant with that factor off")
    ap.add_argument("--model-error-sigma", type=float, default=0.2, help="the pushes beside a model error")
    ap.add_argument("--figure", help="draw success against sigma per controller (PNG) to this path")
    ap.add_argument("--clearance", type=float, help="the plans' clearance from the box and the ground, ellipse units "
                    "(default rrt-robust's 0.9)")
    add_pair_arguments(ap)
    args = ap.parse_args()
    conditions = [(f"sigma {float(s):g}", (float(s), 1.0, 1.0, 1.0)) for s in args.sigmas.split(",") if s]
    for e in filter(None, args.model_errors.split(",")):
        f = [1.0, 1.0, 1.0]
        f["mkl".index(e[0])] = float(e[1:])
        conditions.append((f"sigma {args.model_error_sigma:g}, {e[0]} x {e[1:]}", (args.model_error_sigma, *f)))
    controllers = args.controllers.split(",")
    open_store(args.db)
    t0 = time.perf_counter()
    every = plans_for("rrt-robust", args.plans, clearance=args.clearance,
                      pairs=scenarios(args.pairs, args.pair_seed))
    plans = [p for p in every if p[3].found]
    tasks = [((c, label), start, goal, seed, plan, c, cond, args.trials, args.plant, args.clearance)
             for start, goal, seed, plan in plans for label, cond in conditions for c in controllers]
    agg: dict = {}
    with Pool(args.processes, initializer=open_store, initargs=(args.db,)) as pool:
        for key, ok, kept, ok_kept, n, ms, fb, errors in pool.imap_unordered(unit, tasks, chunksize=1):
            a = agg.setdefault(key, [0, 0, 0, 0, [], 0, []])
            a[0] += ok
            a[1] += kept
            a[2] += ok_kept
            a[3] += n
            a[4] += ms
            a[5] += fb
            a[6] += errors
    rows = []
    for label, _ in conditions:
        for c in controllers:
            ok, kept, ok_kept, n, ms, fb, errors = agg[(c, label)]
            q = statistics.quantiles(ms, n=100) if len(ms) > 1 else [ms[0]] * 99
            rows.append((label, c, f"{100 * ok / n:.1f} %", f"{100 * (n - kept) / n:.1f} %",
                         f"{100 * ok_kept / kept:.1f} %" if kept else "-", f"{statistics.median(ms):.2f}",
                         f"{q[98]:.2f}", f"{max(ms):.1f}", fb,
                         f"{statistics.median(errors):.3f}" if errors else "-"))
    if args.figure:
        _figure(args.figure, conditions, controllers, agg)
    print(f"machine: {machine()}\n")
    margin = f", clearance {args.clearance:g}" if args.clearance is not None else ""
    print(f"## {describe(args.pairs, args.pair_seed)} x {args.plans} rrt-robust plans{margin} "
          f"({len(plans)} of {len(every)} found) x {args.trials} trials, "
          f"{args.plant} plant; {time.perf_counter() - t0:.0f} s on {args.processes} processes\n")
    print(f"{composition(every)}\n")
    print(markdown_table(("pushes / model error", "controller", "success", "thrown out", "success of those kept in",
                          "control ms p50", "p99", "max", "fallback steps", "estimate error (median, largest factor)"),
                         rows))


def _figure(path: str, conditions, controllers, agg) -> None:
    """Success (all trials, and of those kept in) against sigma, one line per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sig = [(label, cond[0]) for label, cond in conditions if cond[1:] == (1.0, 1.0, 1.0)]
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for c, marker in zip(controllers, "osD^v<>"):
        xs = [s for _, s in sig]
        ax.plot(xs, [100 * agg[(c, lb)][0] / agg[(c, lb)][3] for lb, _ in sig], marker=marker, label=f"{c}: all trials")
        ax.plot(xs, [100 * agg[(c, lb)][2] / max(agg[(c, lb)][1], 1) for lb, _ in sig], marker=marker, ls="--",
                alpha=0.6, label=f"{c}: kept in the valid states")
    ax.set_xlabel("push sigma (ellipse units, before every step)")
    ax.set_ylabel("success at the plan's end (%)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
