"""Why a plan on a terrain found no path after its tree left the start (a new user's trial, issue 32: a start at
6.5 m/s whose tree ran 5.6 m past goal_x without slowing to the goal gait, and a tree held up 2 steps in, both
answered without advice). A tree that never left its start is explained by terrain_steering (blocked_start, probe_start).

- The tree passed goal_x but no node beyond it holds the goal gait: the gait does not change that much over
  the distance given; the closest node beyond goal_x is named with its relative state against the goal's.
- The tree stopped short of goal_x: random controls are stepped from its farthest node with the planner's own
  rules (terrain_steering.probe); where none makes a node, that branch is a dead end and the ground ahead of it
  is why. Where some would, the policy's steps failed there (its table may not reach the state), and the advice
  says so.
"""

from __future__ import annotations

from service.planning.status import PlanStatus
from service.planning.terrain_steering import probe


def unreached_advice(planner, result, goal, force_max: tuple[float, float]) -> str | None:
    """An advice for a plan on a terrain that found no path, its tree grown past the start and a goal position
    given; None otherwise."""
    gx, c = planner.task.goal_x, result.closest
    if result.found or gx is None or c is None or result.tree_size <= 1 or c.relative_state is None:
        return None
    more = "; or give the plan more time (\"time_budget_ms\")" if result.status == PlanStatus.TIME_BUDGET_EXCEEDED else ""
    X = c.state[0]
    if c.short_of_goal_x == 0.0:
        xd, y = c.relative_state
        return (f"the tree passed X = {gx:g} m (\"goal_x\"), but no node beyond it holds the goal gait: the nearest, at "
                f"X = {X:.2f} m, is at (xdot, y) = ({xd:.2f}, {y:.2f}) against the goal's ({goal[0]:g}, {goal[1]:g}), "
                f"V = {c.v_goal:.3g} (the goal region is V <= {planner.goal_v:g}); the gait does not change that much "
                f"by X = {gx:g} m: put \"goal_x\" farther ahead, or choose a goal gait nearer the start's" + more)
    head, nodes = probe(planner.si, planner.task, c.state, force_max,
                        where=f"the tree's farthest node (X = {X:.2f} m, {c.short_of_goal_x:.2f} m short of \"goal_x\")")
    if nodes == 0:
        return (head + f": none makes a node, so the ground ahead of X = {X:.2f} m ends that branch; a plan needs to "
                "reach it at another speed or apex height, or start elsewhere" + more)
    return (head + f", and {nodes} would make a node: the policy's steps from there failed (its table may not reach "
            "that state)" + (more or "; give the plan more nodes (\"max_nodes\")"))
