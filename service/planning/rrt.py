"""Algorithm 1 of the paper: an RRT whose edges are one-step transitions between limit cycles.

Each iteration: RANDOM_STATE (the state sampler); NEAREST_NEIGHBOR in the tree (Euclidean);
NEW_FIXED_POINT = x_near + (d_xdot cos phi, d_y sin phi) towards the sample, so x_near sits on
the boundary of the new fixed point's funnel (placement.py); SELECT_INPUT (the space's control
sampler: the policy); SIMULATION (the space's propagator). Nodes whose step fails or that are not
valid states are rejected. It stops when a plan is composed of funnels to the goal (a node in the goal
region whose step's fixed point lies in it too: a landing there on another fixed point's step only is
followed by the finishing step onto the goal's cycle, StepOntoGoal, or the search goes on), or when the
termination condition says so. The loop itself is Planner.plan (planner.py).

The named compositions of it with its parts (registered in planners.py):
- "rrt": the algorithm as published (uniform samples, funnels of the whole region of attraction);
- "rrt-goal": the goal as the sample with probability 0.2, and from any node inside the goal's
  region of attraction the step onto the goal's own limit cycle (StepOntoGoal);
- "rrt-robust": rrt-goal composing funnels at half the region (funnel_scale 0.5), nodes ROBUST_MARGIN
  ellipse units inside the valid states (the space's margin, applied before the planner is made), and
  every plan finished with the step onto the goal's cycle.
"""

from __future__ import annotations

from service.planning.goal import FINISH_TRIES, GOAL_V, StepOntoGoal
from service.planning.planner import PlanData, Planner
from service.planning.space import SpaceInformation

#: rrt-robust's nodes keep this many ellipse units inside the valid states (measured at sigma 0.3, bench/robustness.py)
ROBUST_MARGIN = 0.9
#: rrt-robust's funnels and goal connection: nodes at most half the region from their fixed point, the plan
#: ending on the goal's own cycle (measured in bench/robustness.py: pushes of sigma = 0.3 at every apex)
ROBUST_FUNNEL_SCALE = 0.5
ROBUST_CONNECTION = StepOntoGoal(roa_scale=0.5, finish=True)


class RRT(Planner):
    """Algorithm 1: the first plan composed of funnels to the goal."""

    def connect_start(self, data: PlanData) -> None:
        last = self.step_onto_goal(data.tree, 0, data.region, tries=min(FINISH_TRIES, data.term.max_nodes))
        if last is not None:
            self.found(data, last)

    def iterate(self, data: PlanData, x_rand) -> bool:
        tree, region, term = data.tree, data.region, data.term
        near = tree.nearest(x_rand)
        x_fixed = self.choose_fixed_point(tree.state(near), x_rand, data.rng)
        node = self.extend(tree, near, x_fixed, region) if x_fixed is not None else None
        if node is None:
            return False
        if self.composed(tree, node, region):
            self.found(data, node)
            return True
        if term.tree_full(tree.size):
            return True
        # a landing in the goal region on another fixed point's step is not a plan: the controller that
        # lands on that fixed point ends outside; the finishing step onto the goal's own funnel, or search on
        if region.reached(tree.state(node)) or self.connects(data, node):
            room = term.max_nodes + 1 - tree.size
            last = self.step_onto_goal(tree, node, region, tries=min(FINISH_TRIES, room))
            if last is not None:
                self.found(data, last)
                return True
            return term.tree_full(tree.size)
        return False


def rrt(si: SpaceInformation, goal_v: float = GOAL_V) -> RRT:
    return RRT(si, name="rrt", goal_v=goal_v)


def rrt_goal(si: SpaceInformation, goal_v: float = GOAL_V) -> RRT:
    return RRT(si, name="rrt-goal", goal_bias=0.2, goal_connection=StepOntoGoal(), goal_v=goal_v)


def rrt_robust(si: SpaceInformation, goal_v: float = GOAL_V) -> RRT:
    """si: with ROBUST_MARGIN applied (planners.build_planner does)."""
    return RRT(si, name="rrt-robust", goal_bias=0.2, funnel_scale=ROBUST_FUNNEL_SCALE,
               goal_connection=ROBUST_CONNECTION, goal_v=goal_v)
