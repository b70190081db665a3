"""bench/terrain.py's plans on the terrain: one plan per course (family, level, seed), made once and kept in the
bench's state file, then executed by its plan methods.

A plan: the terrain planner (service/planning/terrain_planner.py, rrt-goal by default) on the course, from the
start apex (0, xdot, y) to the goal gait beyond goal_x, seeded with the course's seed, its budget a number of nodes
(Termination(max_nodes): the planner's iterations bound too, 10 a node; no clock, so a plan does not depend on the
machine's load). Its steps' controls are the policy's (--db), else the online law's (Eqs. 5-7 solved at each node,
no policy needed). What is kept of it: found, the planner's time, its tree's size and iterations, and per step the
fixed point and control an executor follows.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

#: The bench's plan-based methods: the controller that follows the plan ("feedback": the policy with --db, else
#: the online law, both measuring the apex height above the last foothold, as the executor does for every
#: terrain-blind controller; the terrain laws measure the apex itself).
PLAN_METHODS = {"plan-feedback": "feedback", "plan-foothold": "online-foothold", "plan-nmpc": "nmpc"}
#: A plan method's failure when the course has no plan within the budget.
NO_PLAN = "no plan"
DEFAULT_PLANNER = "rrt-goal"
DEFAULT_PLAN_NODES = 1000


@dataclass(frozen=True)
class FollowedPlan:
    """What the executor reads of a plan: its steps' (fixed_point, control), as StepTargets."""

    steps: list


def plan_key(family: str, level: float, course: int) -> tuple:
    return (family, float(level), int(course))


def plan_course(terrain, policy, key, cfg: dict) -> dict:
    """The plan of the course `terrain` (key: family, level, course; the course is the seed) for the state file."""
    from service.planning.planners import PlannerConfig
    from service.planning.sampling import online_control_sampler
    from service.planning.termination import Termination
    from service.planning.terrain_planner import build_terrain_planner

    t0 = time.perf_counter()
    planner = build_terrain_planner(policy, PlannerConfig(planner=cfg["planner"]), terrain, goal_x=cfg["goal_x"],
                                    controls=None if policy is not None else online_control_sampler())
    r = planner.plan((0.0, *cfg["start"]), tuple(cfg["goal"]), seed=int(key[2]), include_tree=False,
                     termination=Termination(max_nodes=cfg["plan_nodes"]))
    return {"plan": list(key), "found": r.found, "status": str(r.status), "ms": round(r.elapsed_ms, 1),
            "nodes": r.tree_size, "iterations": r.iterations, "n_steps": r.n_steps,
            "steps": [[*s.fixed_point, *s.control] for s in r.steps] if r.found else [],
            "wall_s": round(time.perf_counter() - t0, 3)}


def followed(row: dict | None) -> FollowedPlan | None:
    """The plan of a state row for the executor; None without one (not found)."""
    from service.planning.controllers import StepTarget

    if row is None or not row["found"]:
        return None
    return FollowedPlan([StepTarget((s[0], s[1]), (s[2], s[3], s[4])) for s in row["steps"]])


def controller_name(method: str, policy) -> str:
    """The execution controller of a plan method (feedback: the policy, or the online law without one)."""
    name = PLAN_METHODS[method]
    if name == "feedback":
        return "policy" if policy is not None else "online"
    return name
