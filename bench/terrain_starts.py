"""Plans from starts just before an obstacle, drawn across the box: a gap, a step up or a step down 0.1-1.2 m ahead.

    .venv/bin/python -m bench.terrain_starts [--cases 150] [--seed 11] [--db URL] [--planners rrt-goal,rrt-robust]

Each case: a start (0, xdot, Y) with xdot uniform in [0.5, 6.5] m/s and Y in [1.05, 1.9] m over flat ground at
height 0; the obstacle d ~ U(0.1, 1.2) m ahead of it (in turn a gap of width U(0.1, 0.8) m, a step up or down of
U(0.05, 0.3) m); a goal gait uniform in xdot [1, 6], y [1.1, 1.8], reached beyond goal_x = 6 m. Each planner
plans it (seed 0, at most 300 nodes, no clock: the same tree under any load) with the policy of --db (else the
online law), and every plan found is re-simulated on the reference path. Reported per obstacle and planner: plans
found, verified, starts answered at once as blocked by the ground (terrain_steering.blocked_start) and trees that
never left their start. The terrain planner's fallback onto the footholds (docs/design/terrain.md) is what this
measures: a new user's gap just ahead of the start was never planned over before it.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from bench._common import machine, markdown_table, open_store, policy

KINDS = ("gap", "up", "down")
GOAL_X = 6.0


def cases(n: int, seed: int) -> list[tuple[str, list, tuple, tuple]]:
    """(kind, segments, start, goal) for n cases, the kinds in turn."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        kind = KINDS[k % 3]
        d = float(rng.uniform(0.1, 1.2))
        if kind == "gap":
            segments = [[-2.0, d, 0.0], [d + float(rng.uniform(0.1, 0.8)), 15.0, 0.0]]
        else:
            h = float(rng.uniform(0.05, 0.3)) * (1 if kind == "up" else -1)
            segments = [[-2.0, d, 0.0], [d, 15.0, h]]
        start = (0.0, float(rng.uniform(0.5, 6.5)), float(rng.uniform(1.05, 1.9)))
        out.append((kind, segments, start, (float(rng.uniform(1, 6)), float(rng.uniform(1.1, 1.8)))))
    return out


def run(n: int, seed: int, planners: list[str], pol) -> str:
    from service.planning.planners import PlannerConfig
    from service.planning.sampling import online_control_sampler
    from service.planning.terrain_planner import build_terrain_planner
    from service.planning.terrain_verify import verify_terrain_plan
    from service.planning.termination import Termination
    from workers.model.terrain import Terrain

    controls = None if pol is not None else online_control_sampler()
    counts = defaultdict(lambda: defaultdict(int))
    for kind, segments, start, goal in cases(n, seed):
        terrain = Terrain.from_segments(segments)
        for name in planners:
            p = build_terrain_planner(pol, PlannerConfig(planner=name), terrain, goal_x=GOAL_X, controls=controls)
            r = p.plan(start, goal, seed=0, termination=Termination(max_nodes=300))
            c = counts[(kind, name)]
            c["cases"] += 1
            c["found"] += r.found
            c["verified"] += bool(r.found and verify_terrain_plan(r, start, goal, terrain, goal_x=GOAL_X).verified)
            c["blocked"] += p.blocked is not None
            c["stuck"] += not r.found and r.tree_size <= 1 and p.blocked is None
    rows = [(kind, name, c["cases"], c["found"], c["verified"], c["blocked"], c["stuck"])
            for (kind, name), c in sorted(counts.items())]
    head = (f"machine: {machine()}\n\n{n} cases, seed {seed}, controls: "
            f"{'the policy ' + str(pol.policy_id) if pol is not None else 'the online law'}, 300 nodes, goal_x {GOAL_X:g} m\n")
    return head + "\n" + markdown_table(("obstacle", "planner", "cases", "found", "verified (reference path)",
                                         "blocked at the start (answered at once)", "tree never left its start"),
                                        rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, default=150)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--planners", default="rrt-goal,rrt-robust")
    ap.add_argument("--db", help="a store holding a policy (default: the online law's controls, no policy)")
    args = ap.parse_args()
    if args.db:
        open_store(args.db)
    print(run(args.cases, args.seed, [p for p in args.planners.split(",") if p], policy() if args.db else None))


if __name__ == "__main__":
    main()
