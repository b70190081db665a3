"""How plans end (issue 27): per planner, over seeded random start/goal pairs across the box, the plans found and
the share whose last fixed point lies outside the goal region (target: 0), and the plans with a step on an
extrapolated funnel (outside the policy's training hull).

    .venv/bin/python -m bench.goal_composition --db URL [--pairs 40] [--pair-seed 1] [--budget-ms 2000]
"""

from __future__ import annotations

import argparse

from bench._common import (add_pair_arguments, composition, describe, machine, markdown_table, open_store,
                           planner_config, policy, scenarios)


def main() -> None:
    from service.planning.planners import PLANNERS
    from service.planning.termination import Termination

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True)
    ap.add_argument("--planners", default=",".join(PLANNERS))
    ap.add_argument("--budget-ms", type=float, default=2000.0, help="each plan's time budget (sst uses all of it)")
    add_pair_arguments(ap)
    args = ap.parse_args()
    open_store(args.db)
    pairs = scenarios(args.pairs or 40, args.pair_seed)
    from service.planning.planners import build_planner

    rows = []
    for name in args.planners.split(","):
        p = build_planner(policy(), config=planner_config(name))
        plans = [(s, g, i, p.plan(s, g, seed=i, include_tree=False,
                                 termination=Termination(max_nodes=1000, time_budget_ms=args.budget_ms)))
                 for i, (s, g) in enumerate(pairs)]
        rows.append((name, f"{sum(r.found for *_, r in plans)} of {len(plans)}", composition(plans)))
    print(f"machine: {machine()}\n")
    print(f"## {describe(len(pairs), args.pair_seed)}, plan seed = the pair's index, "
          f"max_nodes 1000, budget {args.budget_ms:g} ms\n")
    print(markdown_table(("planner", "found", "how the found plans end"), rows))


if __name__ == "__main__":
    main()
