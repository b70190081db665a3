"""SST: an asymptotically near-optimal planner over the funnels (Li, Littlefield and Bekris,
"Asymptotically optimal sampling-based kinodynamic planning", IJRR 2016; OMPL's control::SST).

RRT* needs a steering function (join two given states exactly), which the apex map has not; SST
needs only forward propagation. Each iteration: a state sample; BEST_NEAR, the cheapest active node
within `selection_radius` of it (the nearest when none is); one step from it, as Algorithm 1 takes
one (NEW_FIXED_POINT towards the sample, the policy's control), the fixed point placed so that the
node lies at V = `level` of it, `level` drawn uniformly in [min_level, 1] x funnel_scale (a random
propagation, as SST's MonteCarlo-Prop draws a random control and duration); then
IS_NODE_LOCALLY_BEST: the new node is kept only if it is the cheapest yet inside its witness's
`pruning_radius` (a sparse set of witnesses, each with one representative node); the representative
it replaces becomes inactive, and inactive leaves are removed up the tree. Branches that cannot beat
the best plan found so far are not extended (branch and bound). It is anytime: it runs until the time
budget or max_nodes and answers with the best plan, with the cost of the first one and every
improvement (`cost_history`).

Radii are in ellipse units (the metric (dxdot / s1, dy / s2), one unit = the region's semi-axis).
The objective (objective.py): a plan's energy or its steps. RRT's sibling over the same Planner (planner.py).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from service.planning.goal import GOAL_V, StepOntoGoal
from service.planning.objective import DEFAULT_OBJECTIVE, OBJECTIVES, Objective
from service.planning.planner import PlanData, Planner
from service.planning.result import CostPoint
from service.planning.rrt import ROBUST_CONNECTION, ROBUST_FUNNEL_SCALE
from service.planning.space import SpaceInformation
from service.planning.tree import PrunedTree

#: Radii in ellipse units, measured (the paper's four scenarios x 4 seeds, 2 s; median energy against
#: rrt-goal's): selection/pruning 0.4/0.2 gave 0.72-0.81 of it, 0.6/0.1 0.71-0.76, 0.8/0.1 0.69-0.77,
#: 0.4/0.05 0.70-0.81, 0.2/0.1 0.74-0.78.
SELECTION_RADIUS = 0.6
PRUNING_RADIUS = 0.1


class Witnesses:
    """SST's witness set: points in ellipse units, in an array that grows (a linear scan finds the nearest),
    each with its representative node (None once removed)."""

    def __init__(self, capacity: int = 256):
        self.points = np.empty((capacity, 2))
        self.reps: list[int | None] = []
        self.n = 0

    def add(self, z, rep: int) -> None:
        if self.n == len(self.points):
            self.points = np.concatenate([self.points, np.empty_like(self.points)])
        self.points[self.n] = z
        self.reps.append(rep)
        self.n += 1

    def nearest(self, z) -> tuple[int, float]:
        """(index, squared distance) of the nearest witness; (-1, inf) when there is none."""
        if self.n == 0:
            return -1, math.inf
        d = self.points[:self.n] - z
        d2 = (d * d).sum(1)
        k = int(np.argmin(d2))
        return k, float(d2[k])


@dataclass
class SSTData(PlanData):
    """A plan of SST while it runs: besides PlanData, the best plan's cost, the costs found so far, the
    witnesses and the nodes of the best plan (never pruned)."""

    best_cost: float = math.inf
    history: list[CostPoint] = field(default_factory=list)
    witnesses: Witnesses = field(default_factory=Witnesses)
    protected: set = field(default_factory=lambda: {0})


class SST(Planner):
    """SST over a SpaceInformation, with the goal connection of rrt-goal (StepOntoGoal)."""

    anytime = True

    def __init__(self, si: SpaceInformation, *, name: str = "sst", objective: Objective = OBJECTIVES[DEFAULT_OBJECTIVE],
                 selection_radius: float = SELECTION_RADIUS, pruning_radius: float = PRUNING_RADIUS,
                 min_level: float | None = None, goal_bias: float = 0.2, funnel_scale: float = 1.0,
                 goal_connection: StepOntoGoal | None = StepOntoGoal(), goal_v: float = GOAL_V):
        super().__init__(si, name=name, goal_bias=goal_bias, funnel_scale=funnel_scale,
                         goal_connection=goal_connection, goal_v=goal_v)
        min_level = objective.min_level if min_level is None else min_level
        if not (selection_radius > 0 and pruning_radius >= 0 and 0 < min_level <= 1):
            raise ValueError("selection_radius > 0, pruning_radius >= 0 and min_level in (0, 1] are required")
        self.objective = objective
        self.selection_radius = float(selection_radius)
        self.pruning_radius = float(pruning_radius)
        self.min_level = float(min_level)
        self._unit = np.array([1.0 / si.lyapunov.s1, 1.0 / si.lyapunov.s2])

    # -- the hooks ---------------------------------------------------------------------
    def create_data(self, **fields) -> SSTData:
        data = SSTData(**fields)
        data.witnesses.add(np.asarray(data.start) * self._unit, 0)
        return data

    def new_tree(self, capacity: int) -> PrunedTree:
        return PrunedTree(capacity, self.si.to_paper)

    def found(self, data: SSTData, node: int) -> None:
        """A plan ends at `node`: the best one when it is cheaper than the best yet."""
        tree = data.tree
        c = tree.cost[node]
        tree.active[node] = False  # a plan ends there: nothing is extended from the goal region
        if c < data.best_cost:
            data.protected.clear()
            data.protected.update(tree.path_to(node))
            data.node, data.best_cost = node, c
            steps = self.steps_to(tree, node, data.region)
            data.history.append(CostPoint(elapsed_ms=(time.perf_counter() - data.t0) * 1e3, cost=c,
                                          n_steps=len(steps), energy_j=sum(s.energy_j for s in steps)))

    def connect_start(self, data: SSTData) -> None:
        last = self.onto_goal(data, 0)
        if last is not None:
            self.found(data, last)

    def iterate(self, data: SSTData, x_rand) -> bool:
        tree, region = data.tree, data.region
        sel = self.best_near(tree, x_rand, data.best_cost)
        if sel is None:
            return True  # nothing left that can beat the best plan: it is optimal over this tree
        x_fixed = self.choose_fixed_point(tree.state(sel), x_rand, data.rng)
        node = self.extend(tree, sel, x_fixed, region) if x_fixed is not None else None
        if node is None:
            return False
        self.grown(tree, sel, node)
        if tree.cost[node] >= data.best_cost or not self.locally_best(data, node):
            tree.remove(node)
            return False
        if self.composed(tree, node, region):
            self.found(data, node)
        # a landing in the goal region on another fixed point's step is not a plan (rrt.py): the finishing step
        elif region.reached(tree.state(node)) or self.connects(data, node):
            last = self.onto_goal(data, node)
            if last is not None:
                if tree.cost[last] < data.best_cost:
                    self.found(data, last)
                else:
                    tree.remove(last)
        return data.term.tree_full(tree.count())

    def extra(self, data: SSTData) -> dict:
        history = data.history
        return {"objective": self.objective.name, "first_cost": history[0].cost if history else None,
                "cost_history": history}

    # -- the pieces of SST ------------------------------------------------------------
    def choose_fixed_point(self, x_near, x_rand, rng: np.random.Generator):
        """NEW_FIXED_POINT with the node at a random level of the new funnel (SST's random propagation)."""
        return self.placement.choose(x_near, x_rand, rng, rng.uniform(self.min_level, 1.0))

    def grown(self, tree: PrunedTree, parent: int, node: int) -> None:
        tree.cost[node] = tree.cost[parent] + self.objective.step_cost(tree.outcome[node])

    def onto_goal(self, data: SSTData, node: int) -> int | None:
        """The finishing step: its node (costed) when it lands in the goal region."""
        last = self.step_onto_goal(data.tree, node, data.region)
        if last is not None:
            self.grown(data.tree, node, last)
        return last

    def best_near(self, tree: PrunedTree, x, bound: float) -> int | None:
        """BEST_NEAR: the cheapest active node within selection_radius of x, else the nearest active one;
        None when no active node can still beat `bound` (the best plan's cost)."""
        n = tree.size
        z = (tree.states[:n] - np.asarray(x, float)) * self._unit
        d2 = (z * z).sum(1)
        cost = tree.cost[:n]
        usable = tree.active[:n] & (cost + self.objective.lower_bound() < bound)
        if not usable.any():
            return None
        near = usable & (d2 <= self.selection_radius ** 2)
        if near.any():
            return int(np.flatnonzero(near)[np.argmin(cost[near])])
        return int(np.flatnonzero(usable)[np.argmin(d2[usable])])

    def locally_best(self, data: SSTData, node: int) -> bool:
        """IS_NODE_LOCALLY_BEST, then the pruning: keep `node` if it is its witness's cheapest; the witness's
        previous representative becomes inactive and inactive leaves are removed up the tree."""
        tree, witnesses = data.tree, data.witnesses
        z = tree.states[node] * self._unit
        k, d2 = witnesses.nearest(z)
        if k < 0 or d2 > self.pruning_radius ** 2:
            witnesses.add(z, node)
            return True
        rep = witnesses.reps[k]
        if rep is not None and tree.alive(rep) and tree.cost[rep] <= tree.cost[node]:
            return False
        witnesses.reps[k] = node
        if rep is not None and tree.alive(rep):
            tree.active[rep] = False
            tree.prune_up(rep, data.protected)
        return True


def sst(si: SpaceInformation, goal_v: float = GOAL_V, *, objective: Objective = OBJECTIVES[DEFAULT_OBJECTIVE],
        margin: bool = False, selection_radius: float = SELECTION_RADIUS, pruning_radius: float = PRUNING_RADIUS) -> SST:
    """SST with rrt-goal's goal bias and goal connection; margin: rrt-robust's funnel rules too (nodes at most
    half the region from their fixed point, the plan ending on the goal's own cycle; the space's ROBUST_MARGIN,
    applied by planners.build_planner), for plans meant for execution."""
    if margin:
        return SST(si, objective=objective, selection_radius=selection_radius, pruning_radius=pruning_radius,
                   funnel_scale=ROBUST_FUNNEL_SCALE, goal_connection=ROBUST_CONNECTION, goal_v=goal_v)
    return SST(si, objective=objective, selection_radius=selection_radius, pruning_radius=pruning_radius,
               goal_v=goal_v)
