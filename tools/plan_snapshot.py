"""Plans of a fixed set, written as JSON, to show that a refactor of the planners changes no plan.

    python -m tools.plan_snapshot --checkpoint /tmp/quick.safetensors --out /tmp/plans-before.json
    ... change the planners ...
    python -m tools.plan_snapshot --checkpoint /tmp/quick.safetensors --out /tmp/plans-after.json
    cmp /tmp/plans-before.json /tmp/plans-after.json

30 seeded (start, goal) pairs across the box (service.planning.scenarios.random_pairs) with every planner
configuration (each planner, SST with each objective and the margin, a clearance, a step bound, verified
funnels) on the tests' quick policy (tests/fitted.py). The policy is fitted once and its checkpoint kept at
--checkpoint, so both runs plan with the same weights. No time budget: a plan depends on the seed only.
What is written: each plan's status, states, fixed points, controls, step costs, node and iteration counts
and its tree; not its elapsed times.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

#: (label, PlannerConfig keywords): every planner, and each option that changes how one plans.
CONFIGS = (
    ("rrt", {"planner": "rrt"}),
    ("rrt-goal", {"planner": "rrt-goal"}),
    ("rrt-robust", {"planner": "rrt-robust"}),
    ("sst", {"planner": "sst"}),
    ("sst-steps", {"planner": "sst", "objective": "steps"}),
    ("sst-margin", {"planner": "sst", "margin": True}),
    ("rrt-goal-clearance", {"planner": "rrt-goal", "clearance": 0.5}),
    ("rrt-goal-step-v", {"planner": "rrt-goal", "max_step_v": 0.8}),
    ("rrt-goal-verified", {"planner": "rrt-goal", "funnels": "verified"}),
    ("sst-verified", {"planner": "sst", "funnels": "verified"}),
)
#: Timing only: left out, as it differs run to run.
TIMES = {"elapsed_ms"}


def policy_at(checkpoint: Path):
    """The quick policy from `checkpoint`, fitted (tests/fitted.py) and written there first if it is not yet."""
    from workers.policy import load_checkpoint, sha256_hex

    if not checkpoint.exists():
        from tests.fitted import fitted_row

        checkpoint.write_bytes(fitted_row().checkpoint)
    blob = checkpoint.read_bytes()
    return load_checkpoint(blob, sha256_hex(blob), policy_id=1)


def verified_funnels():
    """Funnels verified at a grid of fixed points, their levels varying over it (made up, not measured: they
    exercise the planners' placement on verified funnels)."""
    from service.planning.space import VerifiedFunnels

    points = tuple((0.5 + 0.75 * i, 1.1 + 0.15 * j) for i in range(9) for j in range(7))
    levels = tuple(0.4 + 0.5 * ((3 * i + 5 * j) % 7) / 6 for i in range(9) for j in range(7))
    return VerifiedFunnels(points=points, levels=levels)


def config_of(fields: dict):
    """The PlannerConfig of a CONFIGS entry: sst's options in their typed model, the funnels made."""
    from service.planning.planners import PLANNERS, PlannerConfig

    fields = dict(fields)
    options = PLANNERS[fields["planner"]].options
    given = {k: fields.pop(k) for k in list(fields) if k in options.model_fields}
    if fields.pop("funnels", None) == "verified":
        fields["funnels"] = verified_funnels()
    return PlannerConfig(**fields, options=options(**given))


def plan_all(policy, *, n_pairs: int, max_nodes: int) -> dict:
    from service.planning.planners import build_planner
    from service.planning.scenarios import random_pairs
    from service.planning.termination import Termination

    pairs = random_pairs(n_pairs, seed=30)
    out = {}
    for label, options in CONFIGS:
        planner = build_planner(policy, config_of(options))
        rows = []
        for k, (start, goal) in enumerate(pairs):
            r = planner.plan(start, goal, seed=k, termination=Termination(max_nodes=max_nodes))
            row = r.model_dump(mode="json", exclude=TIMES)
            for point in row.get("cost_history") or []:
                point.pop("elapsed_ms", None)
            rows.append({"start": start, "goal": goal, "seed": k, "plan": row})
        out[label] = rows
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True, help="the quick policy's checkpoint (written if absent)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--pairs", type=int, default=30)
    ap.add_argument("--max-nodes", type=int, default=300)
    args = ap.parse_args(argv)
    plans = plan_all(policy_at(args.checkpoint), n_pairs=args.pairs, max_nodes=args.max_nodes)
    args.out.write_text(json.dumps(plans, sort_keys=True, indent=1) + "\n")
    found = {label: sum(r["plan"]["found"] for r in rows) for label, rows in plans.items()}
    print(json.dumps(found))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
