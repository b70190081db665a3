"""Verified funnels of a store's policy: c* per fixed point, for the policy and the online solve.

    .venv/bin/python -m bench.funnels --db URL [--controllers policy,online] [--online-points 8]
                                      [--figure docs/figures/funnels.png]

Runs a funnels job (workers/funnels.py: 2,000 seeded states per fixed point, one step on the reference
path, 95 % one-sided Clopper-Pearson lower bound >= 99 %) for each controller whose funnels the store does
not hold yet: the policy on every fixed point of its table, online on --online-points of them (spread over
the table; its funnel is sampled in V <= 4, so c* may exceed the assumed c = 1). Then prints c* per fixed
point and the summary, and draws the figure.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from bench._common import machine, markdown_table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True, help="a store with a trained policy")
    ap.add_argument("--controllers", default="policy,online")
    ap.add_argument("--online-points", type=int, default=8, help="fixed points the online funnel is verified on")
    ap.add_argument("--num-cpus", type=int, default=None)
    ap.add_argument("--figure", help="write the policy's funnels (PNG)")
    args = ap.parse_args()

    from db.store import Store
    from workers.funnels import policy_fixed_points, submit_funnels_job
    from workers.funnels_job import run_funnels_job

    store = Store(args.db)
    policy = store.policies.get(with_checkpoint=False)
    print(f"machine: {machine()}\n\npolicy {policy.id} of {args.db}\n")
    for controller in [c.strip() for c in args.controllers.split(",") if c.strip()]:
        points = policy_fixed_points(store, policy.id)
        if controller == "online" and args.online_points < len(points):
            step = len(points) / args.online_points
            points = [points[int(i * step + step / 2)] for i in range(args.online_points)]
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
                                                        f"{rows[0].n} states per fixed point, reference path"))
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
