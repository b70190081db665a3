"""The paper's four planning scenarios (Fig. 6 and 7), run over seeds and verified."""

from __future__ import annotations

import numpy as np

from service.planning.rrt import PLANNERS, PlannerConfig, build_planner
from service.planning.termination import Termination
from service.planning.verify import verify_plan
from workers.reference_data import PAPER_SCENARIOS


def run_scenarios(policy, *, planners=tuple(PLANNERS), seeds=range(10), max_nodes: int = 1000,
                  verify: bool = True) -> list[dict]:
    """One row per (planner, scenario): found and verified counts, steps (median, range), the paper's steps."""
    out = []
    seeds = list(seeds)
    for name in planners:
        planner = build_planner(policy, config=PlannerConfig(planner=name))
        for start, goal, paper_steps in PAPER_SCENARIOS:
            found, verified, steps, ms = 0, 0, [], []
            for seed in seeds:
                r = planner.plan(start, goal, seed=seed, termination=Termination(max_nodes=max_nodes),
                                 include_tree=False)
                ms.append(r.elapsed_ms)
                if r.found:
                    found += 1
                    steps.append(r.n_steps)
                    if verify and verify_plan(r, start, goal).verified:
                        verified += 1
            out.append({"planner": name, "start": start, "goal": goal, "paper_steps": paper_steps, "n": len(seeds),
                        "found": found, "verified": verified if verify else None,
                        "median_steps": float(np.median(steps)) if steps else None,
                        "min_steps": min(steps) if steps else None, "max_steps": max(steps) if steps else None,
                        "median_ms": float(np.median(ms)) if ms else None})
    return out
