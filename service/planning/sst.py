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
The objective: `energy` (a step's MCOT x m g x distance, Eq. 8's numerator, from the propagator that
simulates it) or `steps`.
"""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np

from service.planning.goal import GOAL_V, GoalRegion
from service.planning.result import CostPoint, PlanResult, TreeNode
from service.planning.rrt import RRT, ROBUST_MARGIN, StepOntoGoal, Tree
from service.planning.sampling import GoalBiasedSampler
from service.planning.space import SpaceInformation
from service.planning.status import PlanStatus
from service.planning.termination import Termination
from workers.model.equations import step_energy

Objective = Literal["energy", "steps"]
OBJECTIVES = ("energy", "steps")
#: Radii in ellipse units, measured (the paper's four scenarios x 4 seeds, 2 s; median energy against
#: rrt-goal's): selection/pruning 0.4/0.2 gave 0.72-0.81 of it, 0.6/0.1 0.71-0.76, 0.8/0.1 0.69-0.77,
#: 0.4/0.05 0.70-0.81, 0.2/0.1 0.74-0.78.
SELECTION_RADIUS = 0.6
PRUNING_RADIUS = 0.1
#: The lowest funnel level a step's node is placed at, per objective: energy gains from short steps (0.25),
#: the fewest steps from the longest (0.9: medians 4, 4, 3, 4 on the paper's scenarios against 4, 4, 3, 5 at 0.25).
MIN_LEVEL = {"energy": 0.25, "steps": 0.9}


class PrunedTree(Tree):
    """A tree whose nodes carry a cost and can be made inactive and removed (SST's pruning)."""

    def __init__(self, capacity: int = 64):
        super().__init__(capacity)
        # arrays, not lists: BEST_NEAR reads them whole every iteration
        self.cost = np.zeros(len(self.states))
        self.active = np.zeros(len(self.states), dtype=bool)
        self.removed: list[bool] = []
        self.children: list[int] = []
        self.n_removed = 0

    def add(self, state, parent: int, fixed_point=None, control=None, mcot=None, distance=None) -> int:
        i = super().add(state, parent, fixed_point, control, mcot, distance)
        if len(self.cost) < len(self.states):
            grow = len(self.states) - len(self.cost)
            self.cost = np.concatenate([self.cost, np.zeros(grow)])
            self.active = np.concatenate([self.active, np.zeros(grow, dtype=bool)])
        self.cost[i], self.active[i] = 0.0, True
        self.removed.append(False)
        self.children.append(0)
        if parent >= 0:
            self.children[parent] += 1
        return i

    def alive(self, i: int) -> bool:
        return not self.removed[i]

    def count(self) -> int:
        return self.size - self.n_removed

    def remove(self, i: int) -> None:
        self.removed[i], self.active[i] = True, False
        self.n_removed += 1
        if self.parent[i] >= 0:
            self.children[self.parent[i]] -= 1

    def nodes(self) -> list[TreeNode]:
        """The nodes still in the tree, renumbered (a removed node's parent is never a kept node's)."""
        keep = [i for i in range(self.size) if not self.removed[i]]
        new = {old: k for k, old in enumerate(keep)}
        return [TreeNode(state=self.state(i), parent=new.get(self.parent[i], -1), fixed_point=self.fixed_point[i],
                         control=self.control[i]) for i in keep]


class Witnesses:
    """SST's witness set: points in ellipse units, in an array that grows (a linear scan finds the nearest)."""

    def __init__(self, capacity: int = 256):
        self.points = np.empty((capacity, 2))
        self.n = 0

    def add(self, z) -> None:
        if self.n == len(self.points):
            self.points = np.concatenate([self.points, np.empty_like(self.points)])
        self.points[self.n] = z
        self.n += 1

    def nearest(self, z) -> tuple[int, float]:
        """(index, squared distance) of the nearest witness; (-1, inf) when there is none."""
        if self.n == 0:
            return -1, math.inf
        d = self.points[:self.n] - z
        d2 = (d * d).sum(1)
        k = int(np.argmin(d2))
        return k, float(d2[k])


class SST(RRT):
    """SST over a SpaceInformation, with the goal connection of rrt-goal (StepOntoGoal)."""

    def __init__(self, si: SpaceInformation, *, name: str = "sst", objective: Objective = "energy",
                 selection_radius: float = SELECTION_RADIUS, pruning_radius: float = PRUNING_RADIUS,
                 min_level: float | None = None, goal_bias: float = 0.2, funnel_scale: float = 1.0,
                 goal_connection: StepOntoGoal | None = StepOntoGoal(), goal_v: float = GOAL_V):
        super().__init__(si, name=name, goal_bias=goal_bias, funnel_scale=funnel_scale,
                         goal_connection=goal_connection, goal_v=goal_v)
        if objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {objective!r}; choose one of {', '.join(OBJECTIVES)}")
        min_level = MIN_LEVEL[objective] if min_level is None else min_level
        if not (selection_radius > 0 and pruning_radius >= 0 and 0 < min_level <= 1):
            raise ValueError("selection_radius > 0, pruning_radius >= 0 and min_level in (0, 1] are required")
        self.objective = objective
        self.selection_radius = float(selection_radius)
        self.pruning_radius = float(pruning_radius)
        self.min_level = float(min_level)
        self._unit = np.array([1.0 / si.lyapunov.s1, 1.0 / si.lyapunov.s2])

    # -- the pieces of SST ------------------------------------------------------------
    def step_cost(self, tree: PrunedTree, node: int) -> float:
        if self.objective == "steps":
            return 1.0
        p = self.si.propagator.params
        return step_energy(tree.mcot[node], p.m, p.g, tree.distance[node])

    def choose_fixed_point(self, x_near, x_rand, rng: np.random.Generator, fraction: float | None = None):
        """NEW_FIXED_POINT with the node at a random level of the new funnel (SST's random propagation)."""
        return super().choose_fixed_point(x_near, x_rand, rng, rng.uniform(self.min_level, 1.0))

    def best_near(self, tree: PrunedTree, x, bound: float) -> int | None:
        """BEST_NEAR: the cheapest active node within selection_radius of x, else the nearest active one;
        None when no active node can still beat `bound` (the best plan's cost)."""
        n = tree.size
        z = (tree.states[:n] - np.asarray(x, float)) * self._unit
        d2 = (z * z).sum(1)
        cost = tree.cost[:n]
        usable = tree.active[:n] & (cost + self._lower_bound() < bound)
        if not usable.any():
            return None
        near = usable & (d2 <= self.selection_radius ** 2)
        if near.any():
            return int(np.flatnonzero(near)[np.argmin(cost[near])])
        return int(np.flatnonzero(usable)[np.argmin(d2[usable])])

    def _lower_bound(self) -> float:
        return 1.0 if self.objective == "steps" else 0.0  # one more step at least; energy: none known

    def locally_best(self, tree: PrunedTree, node: int, witnesses: "Witnesses", reps: list, protected: set) -> bool:
        """IS_NODE_LOCALLY_BEST, then the pruning: keep `node` if it is its witness's cheapest; the witness's
        previous representative becomes inactive and inactive leaves are removed up the tree."""
        z = tree.states[node] * self._unit
        k, d2 = witnesses.nearest(z)
        if k < 0 or d2 > self.pruning_radius ** 2:
            witnesses.add(z)
            reps.append(node)
            return True
        rep = reps[k]
        if rep is not None and tree.alive(rep) and tree.cost[rep] <= tree.cost[node]:
            return False
        reps[k] = node
        if rep is not None and tree.alive(rep):
            tree.active[rep] = False
            self._prune(tree, rep, protected)
        return True

    @staticmethod
    def _prune(tree: PrunedTree, i: int, protected: set) -> None:
        while i > 0 and not tree.active[i] and tree.children[i] == 0 and not tree.removed[i] and i not in protected:
            parent = tree.parent[i]
            tree.remove(i)
            i = parent

    # -- the loop --------------------------------------------------------------------
    def plan(self, start, goal, *, seed: int = 0, termination: Termination | None = None,
             include_tree: bool = True) -> PlanResult:
        t0 = time.perf_counter()
        term = termination or Termination()
        start, goal = (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))
        region = GoalRegion(goal, self.si.lyapunov, self.goal_v)
        history: list[CostPoint] = []
        best = {"node": None, "cost": math.inf}

        def done(status, tree, iterations):
            extra = {"objective": self.objective, "first_cost": history[0].cost if history else None,
                     "cost_history": history}
            node = best["node"]
            return self._result(PlanStatus.FOUND if node is not None else status, tree, node, region, t0, iterations,
                                include_tree, extra)

        if not self.si.validity(start):
            return done(PlanStatus.INVALID_START, None, 0)
        if not self.si.validity(goal):
            return done(PlanStatus.INVALID_GOAL, None, 0)
        tree = PrunedTree(min(term.max_nodes + 1, 4096))
        tree.add(start, -1)
        protected: set = {0}

        def solution(node: int) -> None:
            c = tree.cost[node]
            tree.active[node] = False  # a plan ends there: nothing is extended from the goal region
            if c < best["cost"]:
                path = tree.path_to(node)
                protected.clear()
                protected.update(path)
                best.update(node=node, cost=c)
                steps = self.steps_to(tree, node, region)
                history.append(CostPoint(elapsed_ms=(time.perf_counter() - t0) * 1e3, cost=c, n_steps=len(steps),
                                         energy_j=sum(s.energy_j for s in steps)))

        def grown(parent: int, node: int) -> None:
            tree.cost[node] = tree.cost[parent] + self.step_cost(tree, node)

        def onto_goal(node: int) -> int | None:
            """The finishing step: its node (costed) when it lands in the goal region."""
            last = self.step_onto_goal(tree, node, region)
            if last is not None:
                grown(node, last)
            return last

        if region.reached(start):
            solution(0)
            return done(PlanStatus.FOUND, tree, 0)
        term.start()
        witnesses = Witnesses()
        witnesses.add(np.asarray(start) * self._unit)
        reps: list = [0]
        if self._connects(tree, 0, region):
            last = onto_goal(0)
            if last is not None:
                solution(last)
        sampler = GoalBiasedSampler(self.uniform, goal, self.goal_bias) if self.goal_bias > 0 else self.uniform
        rng = np.random.default_rng(seed)
        status, iterations = PlanStatus.NO_PATH, 0
        while iterations < term.max_iterations:
            if term.out_of_time():
                status = PlanStatus.TIME_BUDGET_EXCEEDED
                break
            iterations += 1
            x_rand = sampler.sample(rng)
            sel = self.best_near(tree, x_rand, best["cost"])
            if sel is None:
                break  # nothing left that can beat the best plan: it is optimal over this tree
            x_fixed = self.choose_fixed_point(tree.state(sel), x_rand, rng)
            node = self.extend(tree, sel, x_fixed, region) if x_fixed is not None else None
            if node is None:
                continue
            grown(sel, node)
            if tree.cost[node] >= best["cost"] or not self.locally_best(tree, node, witnesses, reps, protected):
                tree.remove(node)
                continue
            if self.composed(tree, node, region):
                solution(node)
            # a landing in the goal region on another fixed point's step is not a plan (rrt.py): the finishing step
            elif region.reached(tree.state(node)) or self._connects(tree, node, region):
                last = onto_goal(node)
                if last is not None:
                    if tree.cost[last] < best["cost"]:
                        solution(last)
                    else:
                        tree.remove(last)
            if term.tree_full(tree.count()):
                break
        return done(status, tree, iterations)


def sst(si: SpaceInformation, goal_v: float = GOAL_V, *, objective: Objective = "energy", margin: bool = False,
        selection_radius: float = SELECTION_RADIUS, pruning_radius: float = PRUNING_RADIUS) -> SST:
    """SST with rrt-goal's goal bias and goal connection; margin: rrt-robust's funnel rules too (nodes at most
    half the region from their fixed point, ROBUST_MARGIN inside the valid states, the plan ending on the goal's
    own cycle), for plans meant for execution."""
    if margin:
        return SST(si.with_margin(ROBUST_MARGIN), objective=objective, selection_radius=selection_radius,
                   pruning_radius=pruning_radius, funnel_scale=0.5,
                   goal_connection=StepOntoGoal(roa_scale=0.5, finish=True), goal_v=goal_v)
    return SST(si, objective=objective, selection_radius=selection_radius, pruning_radius=pruning_radius,
               goal_v=goal_v)
