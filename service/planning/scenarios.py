"""The paper's four planning scenarios (Fig. 6 and 7), run over seeds and verified; seeded random ones across the box."""

from __future__ import annotations

import numpy as np

from service.planning.goal import GoalRegion
from service.planning.planners import PLANNERS, PlannerConfig, build_planner
from service.planning.rrt import ROBUST_MARGIN
from service.planning.space import PlanningBox
from service.planning.termination import Termination
from service.planning.verify import verify_plan
from workers.model import OrbitalLyapunov
from workers.model.robot import PAPER, Robot, map_state
from workers.reference_data import PAPER_SCENARIOS


def scenarios_for(robot: Robot = PAPER) -> tuple[tuple[tuple[float, float], tuple[float, float], int], ...]:
    """The paper's four scenarios (start, goal, the paper's steps) placed on `robot` at the same Froude number and
    relative height (map_state): the paper's own, unchanged, for the paper."""
    if robot == PAPER:
        return PAPER_SCENARIOS
    return tuple((map_state(s, PAPER, robot), map_state(g, PAPER, robot), steps) for s, g, steps in PAPER_SCENARIOS)


def random_pairs(n: int, seed: int = 1, box: PlanningBox | None = None, margin: float = ROBUST_MARGIN,
                 lyapunov: OrbitalLyapunov | None = None, *, robot: Robot = PAPER
                 ) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """n seeded (start, goal) pairs uniform in the box (default the robot's) where rrt-robust's nodes may lie
    (`margin` ellipse units of the robot inside it and above its l0: a goal a plan meant for execution can hold),
    each goal outside the start's funnel (V(start; goal) > c: a plan takes steps). Rounded to mm/s and mm, as a
    user types them."""
    box = PlanningBox.for_robot(robot) if box is None else box
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    s1, s2 = lyapunov.s1, lyapunov.s2
    lo = (box.xdot[0] + margin * s1, max(box.y[0], robot.params.l0) + margin * s2)
    hi = (box.xdot[1] - margin * s1, box.y[1] - margin * s2)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        a, b = (tuple(round(float(rng.uniform(lo[i], hi[i])), 3) for i in range(2)) for _ in range(2))
        if GoalRegion(b, lyapunov).v(a) > lyapunov.c:
            out.append((a, b))
    return out


def run_scenarios(policy, *, planners=tuple(PLANNERS), seeds=range(10), max_nodes: int = 1000,
                  verify: bool = True, robot: Robot = PAPER, controls=None) -> list[dict]:
    """One row per (planner, scenario): found and verified counts, steps (median, range), the paper's steps; for
    `robot` (default the paper's), on the paper's scenarios mapped onto it (scenarios_for). controls: a control
    sampler instead of the policy's (planners.space_of)."""
    out = []
    seeds = list(seeds)
    for name in planners:
        planner = build_planner(policy, config=PlannerConfig(planner=name), robot=robot, controls=controls)
        for start, goal, paper_steps in scenarios_for(robot):
            found, verified, steps, ms = 0, 0, [], []
            for seed in seeds:
                r = planner.plan(start, goal, seed=seed, termination=Termination(max_nodes=max_nodes),
                                 include_tree=False)
                ms.append(r.elapsed_ms)
                if r.found:
                    found += 1
                    steps.append(r.n_steps)
                    if verify and verify_plan(r, start, goal, robot=robot).verified:
                        verified += 1
            out.append({"planner": name, "start": start, "goal": goal, "paper_steps": paper_steps, "n": len(seeds),
                        "found": found, "verified": verified if verify else None,
                        "median_steps": float(np.median(steps)) if steps else None,
                        "min_steps": min(steps) if steps else None, "max_steps": max(steps) if steps else None,
                        "median_ms": float(np.median(ms)) if ms else None})
    return out
