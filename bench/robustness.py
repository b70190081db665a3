"""Robustness of executed plans: feedback, open loop and replanning against pushes and model error.

    .venv/bin/python -m bench.robustness --db URL [--plant reference|fast] [--plans 10] [--trials 50]
                                          [--processes 2] [--pairs 40 --pair-seed 1] [--sigmas 0,0.3]

The store at URL holds the policy (e.g. the dense table's, from bench/policy.py). For the paper's
four scenarios (or --pairs seeded random start/goal pairs across the box), --plans plans each (seeds 0..plans-1) by the robust planner (rrt-robust, the one to
execute) and by the default rrt-goal, then --trials seeded trials of every plan on the plant:
pushes sigma in {0, 0.1, 0.2, 0.3, 0.5} (ellipse units, before every step), and at sigma = 0.1 the
plant's mass or leg stiffness off by 10 %. Targets (issue 11): at sigma = 0.3 feedback >= 97 % and
replan >= 99.5 %; with +-10 % mass or stiffness replan >= 99 %; a 50-trial execution <= 2 s on the
reference plant, <= 0.1 s on the fast one.
"""

from __future__ import annotations

import argparse
import statistics
import time
from multiprocessing import Pool

from bench._common import (add_pair_arguments, composition, describe, machine, markdown_table, open_store,
                           planner_config, plans_for, policy, scenarios)

SIGMAS = (0.0, 0.1, 0.2, 0.3, 0.5)
MODEL_ERRORS = (("m x 0.9", 0.9, 1.0), ("m x 1.1", 1.1, 1.0), ("k x 0.9", 1.0, 0.9), ("k x 1.1", 1.0, 1.1))
CONTROLLERS = ("feedback", "open-loop", "replan")
#: label -> (max_step_v, the conditions it runs, verified funnels)
PLANNER_LABELS = {"rrt-robust": (None, "all", False), "rrt-goal": (None, "sigma 0.3", False),
                  "rrt-goal, max_step_v 0.3": (0.3, "sigma 0.3", False),
                  "rrt-goal, verified funnels": (None, "sigma 0.3", True)}


def unit(task):
    """One plan x one condition x one controller: (key, successes, successes after hold, trials, seconds, largest V)."""
    from service.planning.controllers import make_controller
    from service.planning.execution import Executor, Plant
    key, planner, max_step_v, verified, start, goal, seed, plan, controller, sigma, mf, kf, trials, plant = task
    config = planner_config(planner, max_step_v, verified)
    ex = Executor(make_controller(controller, policy(), goal, planner_config=config), plan, start, goal,
                  plant=Plant(plant, mf, kf), push_sigma=sigma)
    summary, results = ex.run(trials, seed=seed)
    return (key, sum(r.success for r in results), sum(r.success_after_hold for r in results), trials, summary.elapsed_s,
            summary.largest_v, [r.reason for r in results if r.reason])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True, help="a store with a trained policy")
    ap.add_argument("--plant", choices=("reference", "fast"), default="reference")
    ap.add_argument("--plans", type=int, default=10)
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--planners", default=",".join(PLANNER_LABELS),
                    help=f"which of: {'; '.join(PLANNER_LABELS)} (comma-separated; 'verified funnels' needs "
                         "`hopper validate --funnels` on the store first)")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--sigmas", help=f"the pushes (default {','.join(map(str, SIGMAS))}); the model errors run only "
                    "with the default")
    add_pair_arguments(ap)
    args = ap.parse_args()
    open_store(args.db)
    pairs = scenarios(args.pairs, args.pair_seed)
    sigmas = tuple(float(x) for x in args.sigmas.split(",")) if args.sigmas else SIGMAS
    errors = MODEL_ERRORS if not args.sigmas else ()
    t0 = time.perf_counter()
    wanted = [w.strip() for w in args.planners.split(",") if w.strip()]
    labels = {k.replace(",", ""): k for k in PLANNER_LABELS}
    planners = {labels.get(w.replace(",", ""), w): PLANNER_LABELS[labels.get(w.replace(",", ""), w)] for w in wanted}
    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    tasks, found, funnel, paths, ends = [], {}, {}, {}, {}
    for label, (msv, scope, verified) in planners.items():
        name = label.split(",")[0]
        plans = plans_for(name, args.plans, msv, verified, pairs=pairs)
        ends[label] = composition(plans)
        found[label] = (sum(r.found for *_, r in plans), len(plans), statistics.median(r.n_steps for *_, r in plans
                                                                                      if r.found))
        # how far each found plan's own steps leave their fixed point's region: V(x_new; x_fixed)
        worst = [r.largest_step_v for *_, r in plans if r.found]
        funnel[label] = (statistics.median(worst), max(worst), sum(v > 0.3 for v in worst), len(worst))
        paths[label] = [[(st.state, st.fixed_point, st.control) for st in r.steps] if r.found else None for *_, r in plans]
        conditions = [(f"sigma {s:g}", s, 1.0, 1.0) for s in sigmas] + [(n, 0.1, mf, kf) for n, mf, kf in errors]
        if scope != "all" and not args.sigmas:
            conditions = [c for c in conditions if c[0] == scope]
        for s, g, seed, plan in plans:
            if not plan.found:
                continue
            for cname, sigma, mf, kf in conditions:
                for controller in controllers:
                    tasks.append(((label, cname, controller), name, msv, verified, s, g, seed, plan, controller, sigma,
                                  mf, kf, args.trials, args.plant))
    agg: dict = {}
    with Pool(args.processes, initializer=open_store, initargs=(args.db,)) as pool:
        for key, ok, ok_hold, n, secs, vmax, reasons in pool.imap_unordered(unit, tasks, chunksize=2):
            a = agg.setdefault(key, [0, 0, 0, [], 0.0, []])
            a[0] += ok
            a[1] += ok_hold
            a[2] += n
            a[3].append(secs)
            a[4] = max(a[4], vmax or 0.0)
            a[5] += reasons
    total_s = time.perf_counter() - t0
    print(f"machine: {machine()}\n")
    print(f"## {describe(args.pairs, args.pair_seed)} x {args.plans} plans x {args.trials} trials, {args.plant} plant "
          f"(plans found: " + ", ".join(f"{k} {f}/{n}, median {m:g} steps" for k, (f, n, m) in found.items()) + ")\n")
    for label, text in ends.items():
        print(f"- {label}: {text}")
    print()
    print("largest V(x_new; x_fixed) of each found plan (1 is the edge of the step's own region):\n")
    print(markdown_table(("planner", "median", "largest", "plans above 0.3"),
                         [(k, f"{m:.3f}", f"{x:.3f}", f"{n} of {t}") for k, (m, x, n, t) in funnel.items()]))
    if {"rrt-goal", "rrt-goal, max_step_v 0.3"} <= set(paths):
        same = sum(a == b for a, b in zip(paths["rrt-goal"], paths["rrt-goal, max_step_v 0.3"]))
        print(f"\nrrt-goal plans identical with and without max_step_v 0.3 (same seeds): {same} of "
              f"{len(paths['rrt-goal'])}\n")
    conds = [f"sigma {s:g}" for s in sigmas] + [n for n, *_ in errors]
    for label in planners:
        rows = []
        for c in conds:
            cells = []
            for controller in controllers:
                a = agg.get((label, c, controller))
                cells.append(f"{100 * a[0] / a[2]:.1f} % ({100 * a[1] / a[2]:.1f} %)" if a else "-")
            if any(x != "-" for x in cells):
                rows.append((c, *cells))
        print(f"### {label}: success at the plan's end (after the holding steps)\n")
        print(markdown_table(("pushes / model error", *controllers), rows))
        print()
    # the targets
    g = lambda label, c, ctl: 100 * agg[(label, c, ctl)][0] / agg[(label, c, ctl)][2]  # noqa: E731
    main_label = "rrt-robust"
    full = main_label in planners and {"feedback", "replan"} <= set(controllers) and not args.sigmas
    if full:
        checks = [("feedback at sigma 0.3", g(main_label, "sigma 0.3", "feedback"), 97.0),
                  ("replan at sigma 0.3", g(main_label, "sigma 0.3", "replan"), 99.5)] + \
                 [(f"replan, {n}, sigma 0.1", g(main_label, n, "replan"), 99.0) for n, *_ in MODEL_ERRORS]
        print("targets (rrt-robust plans): " + "; ".join(f"{n} {v:.1f} % (>= {t:g}): {'met' if v >= t else 'NOT met'}"
                                                      for n, v, t in checks))
    reasons: dict = {}
    for (label, c, ctl), a in agg.items():
        for r in a[5]:
            k = "a step failed" if r.startswith("step") else "pushed out of the box" if "box" in r else "pushed below l0"
            reasons[(ctl, k)] = reasons.get((ctl, k), 0) + 1
    print("trials that ended early, by controller and reason: " +
          ", ".join(f"{ctl}/{k}: {n}" for (ctl, k), n in sorted(reasons.items())))
    if not full:
        print(f"\nthe bench {time.perf_counter() - t0:.0f} s on {args.processes} processes")
        return
    # the speed of one 50-trial execution, alone on the machine
    from service.planning.controllers import Controller
    from workers.control_laws import PolicyLaw
    from service.planning.execution import Executor, Plant

    speed = {}
    plans = [p for p in plans_for("rrt-robust", 3) if p[3].found]
    for plant in ("reference", "fast"):
        times = []
        for s, goal, seed, plan in plans:
            ex = Executor(Controller(PolicyLaw(policy())), plan, s, goal, plant=Plant(plant), push_sigma=0.3)
            t1 = time.perf_counter()
            ex.run(50, seed=seed)
            times.append(time.perf_counter() - t1)
        speed[plant] = (statistics.median(times), statistics.median(len(p.steps) for *_, p in plans))
    print(f"\nspeed of a 50-trial execution (feedback, sigma 0.3, {len(plans)} plans, median): reference plant "
          f"{speed['reference'][0]:.2f} s (target <= 2 s), fast plant {speed['fast'][0] * 1e3:.0f} ms (target <= 100 ms); "
          f"the whole bench {total_s:.0f} s on {args.processes} processes")


if __name__ == "__main__":
    main()
