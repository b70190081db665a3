"""Verified funnels of a store's policy: c* per fixed point, for the policy and the online solve; and the
all-reference verification beside the hybrid one, fixed point by fixed point.

    .venv/bin/python -m bench.funnels --db URL [--controllers policy,online] [--online-points 8]
                                      [--compare policy] [--compare-points N] [--figure docs/figures/funnels.png]

First the comparison (--compare, "" for none): for each fixed point of the policy's table (or --compare-points
of them, spread over it), the same seeded states and the same controls stepped on the reference path (solve_ivp on
every state: how every funnel was verified before) and on the hybrid path (workers/funnel_steps.py: the fast path
on every state, the reference path on the states whose outcome its measured error could change), in this process
on one core: the time of each (controls and steps), the c* of each, whether every outcome agrees, how many states
the hybrid sent to the reference path, and the largest |V_fast - V_ref| of V_k+1 against the bound the hybrid
assumes. Then, as before, a funnels job (workers/funnels.py: 2,000 seeded states per fixed point, its default path,
95 % one-sided Clopper-Pearson lower bound >= 99 %) for each controller whose funnels the store does not hold yet:
the policy on every fixed point of its table, online on --online-points of them (spread over the table; its funnel
is sampled in V <= 4, so c* may exceed the assumed c = 1). It prints c* per fixed point and the summary, and draws
the figure.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from bench._common import machine, markdown_table

#: What must agree between the two paths for a fixed point (the failing states are compared apart).
SAME = ("c_star", "n_within", "n_met_within", "lower_bound", "share_met", "share_strict")


def spread(points: list, k: int | None) -> list:
    """k of the points spread over the list (all of them when k is None or not fewer)."""
    if k is None or k >= len(points):
        return list(points)
    step = len(points) / k
    return [points[int(i * step + step / 2)] for i in range(k)]


def law_of(policy, controller: str):
    """The control law a funnels job verifies for `policy` (its Lyapunov function and model from its metadata,
    as workers/funnels_job.py builds it), and the level its funnel is sampled in."""
    from workers.control_laws import LAWS, make_law
    from workers.funnels import ONLINE_SAMPLE_LEVEL
    from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov

    lyap = OrbitalLyapunov(**policy.meta["lyapunov"]) if "lyapunov" in policy.meta else OrbitalLyapunov()
    params = HopperParams(**policy.meta["model_params"]) if "model_params" in policy.meta else DEFAULT_PARAMS
    level = ONLINE_SAMPLE_LEVEL if LAWS[controller].solves else lyap.c
    return make_law(controller, policy, lyap, params), lyap, params, level


def compare_point(law, lyap, params, level: float, fixed_point, controller: str, n: int) -> dict:
    """One fixed point verified on the reference path and on the hybrid path, from the same states and controls."""
    import numpy as np

    from workers.funnel_steps import StepErrors, funnel_step, v_next_error_bound
    from workers.funnels import DEFAULT_CONFIDENCE, DEFAULT_TARGET, DEFAULT_V_FLOOR, funnel_level, funnel_samples
    from workers.model import apex_map

    x_i = np.asarray(fixed_point, dtype=float)
    x = funnel_samples(x_i, level, n, 0, lyap)
    v_k = lyap.value(x, x_i)
    t0 = time.perf_counter()
    u = np.asarray(law.batch(np.tile(x_i, (n, 1)), x), dtype=float)
    t_controls = time.perf_counter() - t0
    results, steps = {}, {}
    for method in ("reference", "hybrid"):
        t0 = time.perf_counter()
        steps[method] = funnel_step(x, u, x_i, v_k, lyap, params, method=method, v_floor=DEFAULT_V_FLOOR)
        results[method] = funnel_level(steps[method], x, x_i, v_k, lyap, name=controller, c=level, seed=0,
                                       confidence=DEFAULT_CONFIDENCE, target=DEFAULT_TARGET, method=method,
                                       v_floor=DEFAULT_V_FLOOR, seconds=t_controls + time.perf_counter() - t0)
    ref, hyb = results["reference"], results["hybrid"]
    # the fast path's error on every state, against the bound the hybrid assumes for it
    fast = apex_map(x, u, params, parallel=False)
    both = fast.ok & steps["reference"].ok
    v_fast = lyap.value(fast.next_states[both], x_i)
    bound = v_next_error_bound(fast.next_states[both], x_i, lyap, StepErrors.of(params))
    ratio = float(np.max(np.abs(v_fast - steps["reference"].v_next[both]) / bound, initial=0.0))
    same = ([getattr(ref, k) for k in SAME] == [getattr(hyb, k) for k in SAME]
            and [f[:3] for f in ref.failures] == [f[:3] for f in hyb.failures])
    return {"point": fixed_point, "reference": ref, "hybrid": hyb, "same": same, "ratio": ratio,
            "ok_differs": int((fast.ok != steps["reference"].ok).sum())}


def print_comparison(policy, controller: str, points: list, n: int) -> None:
    from workers.model import apex_map

    law, lyap, params, level = law_of(policy, controller)
    apex_map([points[0]], [[0.2, 0.0, 0.0]], params)  # load the fast kernel outside the timings
    rows, outs = [], []
    for p in points:
        o = compare_point(law, lyap, params, level, p, controller, n)
        outs.append(o)
        ref, hyb = o["reference"], o["hybrid"]
        rows.append((f"({p[0]:.3g}, {p[1]:.3g})", f"{ref.seconds:.2f}", f"{hyb.seconds:.3f}", f"{ref.c_star:.3f}",
                     f"{hyb.c_star:.3f}", "yes" if o["same"] else "**NO**", f"{hyb.n_reference} / {hyb.n}",
                     f"{o['ratio']:.3f}"))
        print(f"  {controller} {p}: reference {ref.seconds:.2f} s, hybrid {hyb.seconds:.3f} s, c* {ref.c_star:.3f} / "
              f"{hyb.c_star:.3f}, same: {o['same']}", flush=True)
    t_ref = sum(o["reference"].seconds for o in outs)
    t_hyb = sum(o["hybrid"].seconds for o in outs)
    n_ref = sum(o["hybrid"].n_reference for o in outs)
    n_all = sum(o["hybrid"].n for o in outs)
    print(f"\n### {controller}: the all-reference verification beside the hybrid, {len(points)} fixed points, {n} states "
          f"each, one process\n")
    print(f"every outcome the same on {sum(o['same'] for o in outs)} of {len(outs)} fixed points; per fixed point "
          f"{t_ref / len(outs):.2f} s (reference) against {t_hyb / len(outs):.3f} s (hybrid), {t_ref / t_hyb:.0f}x; "
          f"{n_ref} of {n_all} states ({100 * n_ref / n_all:.2f} %) went to the reference path; the fast path's "
          f"V_k+1 error reached {max(o['ratio'] for o in outs):.3f} of its bound; {sum(o['ok_differs'] for o in outs)} "
          f"states stepped on one path and failed on the other\n")
    print(markdown_table(("fixed point", "reference s", "hybrid s", "c* reference", "c* hybrid", "all outcomes equal",
                          "on the reference path", "largest error / bound"), rows))
    print()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True, help="a store with a trained policy")
    ap.add_argument("--controllers", default="policy,online")
    ap.add_argument("--online-points", type=int, default=8, help="fixed points the online funnel is verified on")
    ap.add_argument("--compare", default="policy", help="controllers compared path against path ('' for none)")
    ap.add_argument("--compare-points", type=int, default=None, help="fixed points compared (default all)")
    ap.add_argument("--n", type=int, default=2000, help="states per fixed point in the comparison")
    ap.add_argument("--num-cpus", type=int, default=None)
    ap.add_argument("--figure", help="write the policy's funnels (PNG)")
    args = ap.parse_args()

    from db.store import Store
    from workers.funnels import policy_fixed_points, submit_funnels_job
    from workers.funnels_job import run_funnels_job
    from workers.policy import load_policy

    store = Store(args.db)
    policy = store.policies.get(with_checkpoint=False)
    print(f"machine: {machine()}\n\npolicy {policy.id} of {args.db}\n")
    table = policy_fixed_points(store, policy.id)
    compared = [c.strip() for c in args.compare.split(",") if c.strip()]
    if compared:
        loaded = load_policy(store, policy.id)
        for controller in compared:
            k = args.compare_points if controller != "online" else min(args.compare_points or args.online_points,
                                                                       args.online_points)
            print_comparison(loaded, controller, spread(table, k), args.n)
    for controller in [c.strip() for c in args.controllers.split(",") if c.strip()]:
        points = spread(table, args.online_points) if controller == "online" else table
        todo = [p for p in points if p not in store.funnels.done_points(policy.id, controller)]
        if todo:
            t0 = time.perf_counter()
            job = submit_funnels_job(store, policy.id, controller=controller, fixed_points=todo)
            run_funnels_job(store, job, num_cpus=args.num_cpus)
            print(f"{controller}: job {job} verified {len(todo)} fixed points in {time.perf_counter() - t0:.0f} s "
                  f"({(time.perf_counter() - t0) / len(todo):.1f} s per point on the machine's cores)\n")
        rows = [r for r in store.funnels.list(policy.id, controller=controller) if r.fixed_point in set(points)]
        cs = [r.c_star for r in rows]
        print(f"### {controller}: c* on {sum(c > 0 for c in cs)} of {len(rows)} fixed points; "
              f"median {statistics.median(cs):.3f}, "
              f"min {min(cs):.3f}, max {max(cs):.3f}; sampled in V <= {rows[0].c:g}, {rows[0].n} states each, "
              f"{rows[0].method} path, floor V_k <= {rows[0].v_floor:g}\n")
        print(markdown_table(("fixed point", "c*", "met within c*", "lower bound", "met (all)", "Eq. 7 strict (all)"),
                             [(f"({r.fixed_xdot:.3g}, {r.fixed_y:.3g})", f"{r.c_star:.3f}",
                               f"{r.n_met_within} / {r.n_within}", f"{100 * r.lower_bound:.2f} %",
                               f"{100 * r.share_met:.1f} %", f"{100 * r.share_strict:.1f} %") for r in rows]))
        print()
    if args.figure:
        from service.figures.funnel_figure import funnel_figure_png

        rows = store.funnels.list(policy.id, controller="policy")
        Path(args.figure).write_bytes(funnel_figure_png(rows, title=f"policy {policy.id}: verified funnels (c*), "
                                                        f"{rows[0].n} states per fixed point, {rows[0].method} path"))
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
