"""The planner over the funnels, as OMPL's base::Planner: the loop written once, an `iterate` hook per planner.

Planner.plan checks the start and the goal (validity), makes the goal region, the state sampler (goal-biased
or uniform), the seeded rng and the tree, answers a start inside the goal region or its funnel, and runs the
out-of-time loop; each iteration draws a sample and hands it to the planner's `iterate` (rrt.py: Algorithm 1;
sst.py: SST). What one plan holds while it runs is its PlanData (Crocoddyl's data object, `create_data`);
the planner, like a Crocoddyl model, holds only what the request chose. The pieces every planner composes
are here too: the step towards a fixed point (extend), the test that a plan may end at a node (composed) and
the finishing step onto the goal's cycle (step_onto_goal).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from service.planning.goal import FINISH_TRIES, GOAL_V, GoalRegion, StepOntoGoal, within_goal
from service.planning.placement import FunnelPlacement
from service.planning.result import ClosestNode, PlanResult, PlanStep
from service.planning.sampling import GoalBiasedSampler, UniformSampler
from service.planning.space import SpaceInformation
from service.planning.status import PlanStatus
from service.planning.termination import Termination
from service.planning.tree import Tree


@dataclass
class PlanData:
    """One plan while it runs: the request's start, goal, goal region and termination, the sampler and
    rng, the tree, the node the plan ends at (None until one is found) and the iterations so far."""

    start: tuple[float, float]
    goal: tuple[float, float]
    region: GoalRegion
    term: Termination
    sampler: UniformSampler | GoalBiasedSampler
    rng: np.random.Generator
    include_tree: bool
    t0: float = field(default_factory=time.perf_counter)
    tree: Tree | None = None
    node: int | None = None
    iterations: int = 0


class Planner(ABC):
    """A planner over a SpaceInformation. goal_bias: the share of samples that are the goal; funnel_scale:
    each new fixed point is placed so that x_near lies at V = funnel_scale (the paper: 1, on the region's
    boundary); goal_connection: a StepOntoGoal, or None (the paper); name: as results show it (default the
    class's, lower case). anytime: the loop goes on after the first plan (SST), or answers with it (RRT)."""

    anytime: bool = False

    def __init__(self, si: SpaceInformation, *, name: str | None = None, goal_bias: float = 0.0,
                 funnel_scale: float = 1.0, goal_connection: StepOntoGoal | None = None, goal_v: float = GOAL_V):
        self.si = si
        self.name = type(self).__name__.lower() if name is None else name  # RRT: "rrt", as the paper's
        self.goal_bias = float(goal_bias)
        self.funnel_scale = float(funnel_scale)
        self.goal_connection = goal_connection
        self.goal_v = goal_v
        self.placement = FunnelPlacement(si, funnel_scale)

    # -- the hooks -------------------------------------------------------------------------
    def create_data(self, **fields) -> PlanData:
        return PlanData(**fields)

    def new_tree(self, capacity: int) -> Tree:
        return Tree(capacity, self.si.to_paper)

    def found(self, data: PlanData, node: int) -> None:
        """A plan ends at `node`."""
        data.node = node

    @abstractmethod
    def connect_start(self, data: PlanData) -> None:
        """The start lies inside the goal's funnel: the finishing step from it, before the loop."""

    @abstractmethod
    def iterate(self, data: PlanData, x_rand) -> bool:
        """One iteration towards the sample x_rand; True stops the loop (a plan found, or a tree that is full)."""

    def extra(self, data: PlanData) -> dict:
        """What this planner adds to its result."""
        return {}

    # the space's shape (a terrain planner's state gains X: service/planning/terrain_planner.py)
    def planning_state(self, start) -> tuple:
        """The tree's state of a request's start: (xdot, y)."""
        return (float(start[0]), float(start[1]))

    def goal_region(self, goal) -> GoalRegion:
        return GoalRegion(goal, self.si.lyapunov, self.goal_v)

    def state_sampler(self, goal) -> UniformSampler | GoalBiasedSampler:
        """RANDOM_STATE: uniform in the box, the goal itself with probability goal_bias."""
        uniform = self.placement.uniform
        return GoalBiasedSampler(uniform, goal, self.goal_bias) if self.goal_bias > 0 else uniform

    # -- the loop --------------------------------------------------------------------------
    def plan(self, start, goal, *, seed: int = 0, termination: Termination | None = None,
             include_tree: bool = True) -> PlanResult:
        start, goal = self.planning_state(start), (float(goal[0]), float(goal[1]))
        data = self.create_data(start=start, goal=goal, region=self.goal_region(goal),
                                term=termination or Termination(), include_tree=include_tree,
                                sampler=self.state_sampler(goal), rng=np.random.default_rng(seed))
        if not self.si.validity(start):
            return self.result(data, PlanStatus.INVALID_START)
        if not self.si.validity(goal):
            return self.result(data, PlanStatus.INVALID_GOAL)
        data.tree = self.new_tree(min(data.term.max_nodes + 1, 4096))
        data.tree.add(start, -1)
        if data.region.reached(start):
            self.found(data, 0)
            return self.result(data, PlanStatus.FOUND)
        if self.stuck(data):
            return self.result(data, PlanStatus.NO_PATH)
        data.term.start()
        if self.connects(data, 0):
            self.connect_start(data)
        status = PlanStatus.NO_PATH
        if data.node is None or self.anytime:
            while data.iterations < data.term.max_iterations:
                if data.term.out_of_time():
                    status = PlanStatus.TIME_BUDGET_EXCEEDED
                    break
                data.iterations += 1
                if self.iterate(data, data.sampler.sample(data.rng)):
                    break
        return self.result(data, PlanStatus.FOUND if data.node is not None else status)

    # -- the pieces ------------------------------------------------------------------------
    def stuck(self, data: PlanData) -> bool:
        """Whether no step can leave the start whatever the samples (then no path, at once): never on flat ground."""
        return False

    def choose_fixed_point(self, x_near, x_rand, rng: np.random.Generator) -> tuple[float, float] | None:
        """NEW_FIXED_POINT towards x_rand, x_near on the boundary of the funnel (placement.py)."""
        return self.placement.choose(x_near, x_rand, rng)

    def level(self, x_fixed) -> float:
        """The level of x_fixed's funnel: c assumed, or c* verified."""
        return self.si.funnels.level(x_fixed)

    def extend(self, tree: Tree, parent: int, x_fixed, region: GoalRegion | None = None) -> int | None:
        """Add the node the control sampler's step from `parent` towards x_fixed reaches; None when rejected."""
        x = tree.state(parent)
        u = self.si.controls.select(x_fixed, x)
        step = self.si.step(x, u, region.reached if region is not None else None)
        if step is None or not self.si.edge_valid(step.next_state, x_fixed):
            return None
        return tree.add(step.next_state, parent, tuple(x_fixed), u, step)

    def composed(self, tree: Tree, node: int, region: GoalRegion) -> bool:
        """A plan may end at `node`: it lies in the goal region and the funnel its step entered is the goal's
        (the fixed point lies in the goal region, or is the goal itself where the connection finishes on the
        goal's cycle), so a controller that lands on the fixed point rather than where the policy landed ends
        in the goal region too. A start inside the goal region needs no step."""
        fp = tree.fixed_point[node]
        if fp is None:
            return region.reached(tree.state(node))
        c = self.goal_connection
        ends = fp == region.goal if c is not None and c.finish else region.reached(fp)
        return ends and region.reached(tree.state(node))

    def connects(self, data: PlanData, node: int) -> bool:
        """Whether the goal connection applies from `node` (it lies inside the goal's funnel)."""
        c = self.goal_connection
        return c is not None and c.applies(data.region.v(data.tree.state(node)), self.level(data.region.goal))

    def step_onto_goal(self, tree: Tree, node: int, region: GoalRegion, tries: int = FINISH_TRIES) -> int | None:
        """The finishing step from `node` (inside the goal's funnel): onto the goal's cycle, and where the
        policy's step misses the goal region, onto fixed points inside it moved against the miss (FINISH_TRIES
        in all, at most `tries`). The node of the step that lands in the goal region (only that one is added:
        it needs be valid, not inside the nodes' margin, as the goal the caller chose may not be), else None."""
        x, goal, target = tree.state(node), region.goal, region.goal
        for _ in range(tries):
            u = self.si.controls.select(target, x)
            step = self.si.propagator.propagate(x, u)
            if not step.ok:
                return None
            landed = step.next_state
            if region.reached(landed):
                if not (self.si.validity(landed) and self.si.edge_valid(landed, target)):
                    return None
                return tree.add(landed, node, tuple(target), u, step)
            target = within_goal(region, (target[0] - (landed[0] - goal[0]), target[1] - (landed[1] - goal[1])))
            if not self.si.validity(target):
                return None
        return None

    # -- the answer ------------------------------------------------------------------------
    def result(self, data: PlanData, status: PlanStatus) -> PlanResult:
        tree, node, region = data.tree, data.node, data.region
        steps: list[PlanStep] = []
        closest = None
        if tree is not None:
            if node is None:  # not found: report the node closest to the goal
                vs = [region.v(tree.state(i)) if tree.alive(i) else math.inf for i in range(tree.size)]
                c = int(np.argmin(vs))
                closest = ClosestNode(state=tree.state(c), v_goal=vs[c], n_steps=len(tree.path_to(c)) - 1, index=c)
            else:
                steps = self.steps_to(tree, node, region)
        found = status == PlanStatus.FOUND
        return PlanResult(
            found=found, status=status.value, message=status.message, n_steps=len(steps),
            tree_size=tree.count() if tree is not None else 0, iterations=data.iterations,
            policy_id=getattr(self.si.controls, "policy_id", None), planner=self.name, funnels=self.si.funnels.name,
            elapsed_ms=(time.perf_counter() - data.t0) * 1e3, planning_budget_ms=data.term.time_budget_ms, steps=steps,
            largest_step_v=max((s.v_next for s in steps), default=None), closest=closest,
            energy_j=sum(s.energy_j for s in steps) if found else None,
            distance_m=sum(s.distance_m for s in steps) if found else None,
            extrapolated_steps=self.extrapolated(steps) if found else None,
            tree=tree.nodes() if data.include_tree and tree is not None else None, **self.extra(data))

    def extrapolated(self, steps: list[PlanStep]) -> int | None:
        """How many steps aim at an extrapolated funnel (is_extrapolated); None where the policy does not say."""
        if getattr(self.si.controls, "trained", None) is None:
            return None
        return sum(bool(s.extrapolated) for s in steps)

    def is_extrapolated(self, fixed_point) -> bool | None:
        """Whether a fixed point lies outside the policy's training hull with no verified funnel (None: the policy
        records no hull)."""
        hull = getattr(self.si.controls, "trained", None)
        if hull is None:
            return None
        return not hull.contains(fixed_point) and not (self.placement.verified and self.level(fixed_point) > 0)

    def steps_to(self, tree: Tree, node: int, region: GoalRegion) -> list[PlanStep]:
        """The plan's steps from the start to `node`, each with its MCOT, distance and energy."""
        L = self.si.lyapunov
        steps = []
        idx = tree.path_to(node)
        for a, b in zip(idx, idx[1:]):
            fp, nxt, step = tree.fixed_point[b], tree.state(b), tree.outcome[b]
            steps.append(PlanStep(state=tree.state(a), fixed_point=fp, control=tree.control[b], next_state=nxt,
                                  v_next=L.at(nxt, fp), v_goal=region.v(nxt), funnel_level=self.level(fp),
                                  mcot=step.mcot, distance_m=step.distance, energy_j=step.energy,
                                  extrapolated=self.is_extrapolated(fp)))
        return steps
