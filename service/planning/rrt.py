"""Algorithm 1 of the paper: an RRT whose edges are one-step transitions between limit cycles.

Each iteration: RANDOM_STATE (a sampler); NEAREST_NEIGHBOR in the tree (Euclidean);
NEW_FIXED_POINT = x_near + (d_xdot cos phi, d_y sin phi) towards the sample, so x_near sits on
the boundary of the new fixed point's region of attraction; SELECT_INPUT (the policy, as a
control sampler); SIMULATION (a propagator, the fast model). Nodes whose step fails or that
are not valid states (outside the box, apex height <= l0) are rejected. It stops when a node
enters the goal region, or when the termination condition says so.

The planners are compositions of those parts (PLANNERS): "rrt" is the algorithm as published;
"rrt-goal" draws the goal as the sample with probability 0.2 and, from any new node inside the
goal's region of attraction, tries the step onto the goal's own limit cycle at once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from service.planning.goal import GOAL_V, GoalRegion
from service.planning.result import ClosestNode, PlanResult, PlanStep, TreeNode
from service.planning.sampling import GoalBiasedSampler, PolicyControlSampler, UniformSampler
from service.planning.space import DEFAULT_BOX, PlanningBox, StateValidity
from service.planning.status import PlanStatus
from service.planning.termination import Termination
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov, Propagator, StepStatus


@dataclass(frozen=True)
class PlannerVariant:
    """What distinguishes the planners: the goal bias of the sampler, the step onto the goal's cycle,
    and how much margin the composed funnels leave for a push (robust composition):

    roa_scale: each new fixed point is placed so that x_near lies at V = roa_scale (the paper: on the
      region's boundary, 1), and the goal step is taken from V(x; goal) <= roa_scale only;
    edge_margin: nodes keep this far (in ellipse units) inside the valid states (box, ground);
    finish_on_goal: a plan ends with the step onto the goal's own cycle, never on another fixed
      point's step that happens to land in the goal region."""

    goal_bias: float
    goal_step: bool
    roa_scale: float = 1.0
    edge_margin: float = 0.0
    finish_on_goal: bool = False


PLANNERS: dict[str, PlannerVariant] = {
    "rrt": PlannerVariant(goal_bias=0.0, goal_step=False),
    "rrt-goal": PlannerVariant(goal_bias=0.2, goal_step=True),
    # measured in bench/robustness.py: pushes of sigma = 0.3 at every apex
    "rrt-robust": PlannerVariant(goal_bias=0.2, goal_step=True, roa_scale=0.5, edge_margin=0.9, finish_on_goal=True),
}
DEFAULT_PLANNER = "rrt-goal"
#: The planner names, for request models and flags.
PlannerName = Literal["rrt", "rrt-goal", "rrt-robust"]
assert set(get_args(PlannerName)) == set(PLANNERS)
#: NEW_FIXED_POINT draws a new sample when the fixed point falls outside the valid states, at
#: most this many times per iteration (near the box's edge all of them can: then the iteration is rejected).
MAX_RESAMPLES = 32


@dataclass(frozen=True)
class PlannerConfig:
    planner: str = DEFAULT_PLANNER
    box: PlanningBox = DEFAULT_BOX
    goal_v: float = GOAL_V
    min_height: float | None = None  # reject apex heights <= this (default l0)
    max_step_v: float | None = None  # reject an edge whose x_new lands at V(x_new; x_fixed) above this

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}")


    @property
    def variant(self) -> PlannerVariant:
        return PLANNERS[self.planner]


class Tree:
    """Nodes in insertion order (node 0 is the start); grows as needed, so it cannot overflow."""

    def __init__(self, capacity: int = 64):
        self.states = np.empty((max(capacity, 1), 2))
        self.parent: list[int] = []
        self.fixed_point: list[tuple[float, float] | None] = []
        self.control: list[tuple[float, float, float] | None] = []
        self.size = 0

    def add(self, state, parent: int, fixed_point=None, control=None) -> int:
        if self.size == len(self.states):
            self.states = np.concatenate([self.states, np.empty_like(self.states)])
        self.states[self.size] = state
        self.parent.append(parent)
        self.fixed_point.append(fixed_point)
        self.control.append(control)
        self.size += 1
        return self.size - 1

    def state(self, i: int) -> tuple[float, float]:
        return (float(self.states[i, 0]), float(self.states[i, 1]))

    def nearest(self, x) -> int:
        """NEAREST_NEIGHBOR: index of the node closest to x (Euclidean in (xdot, y), as the paper)."""
        return nearest_neighbor(self.states[:self.size], x)

    def path_to(self, node: int) -> list[int]:
        """Node indices from the start to `node`, following parents back."""
        path = []
        while node != -1:
            path.append(node)
            node = self.parent[node]
        return path[::-1]

    def nodes(self) -> list[TreeNode]:
        return [TreeNode(state=self.state(i), parent=self.parent[i], fixed_point=self.fixed_point[i],
                         control=self.control[i]) for i in range(self.size)]


def nearest_neighbor(states: np.ndarray, x) -> int:
    d = states[:, 0] - x[0]
    e = states[:, 1] - x[1]
    return int(np.argmin(d * d + e * e))


def new_fixed_point(x_near, x_rand, deltas: tuple[float, float]) -> tuple[float, float]:
    """x_near + (d_xdot cos phi, d_y sin phi), phi = atan2(y_rand - y_near, xdot_rand - xdot_near)."""
    phi = math.atan2(x_rand[1] - x_near[1], x_rand[0] - x_near[0])
    return (x_near[0] + deltas[0] * math.cos(phi), x_near[1] + deltas[1] * math.sin(phi))


class RRTPlanner:
    def __init__(self, policy, params: HopperParams = DEFAULT_PARAMS, lyapunov: OrbitalLyapunov = OrbitalLyapunov(),
                 config: PlannerConfig | None = None, propagator: Propagator | None = None):
        self.policy = policy
        self.params = params
        self.lyapunov = lyapunov
        self.config = config or PlannerConfig()
        self.valid = StateValidity(self.config.box, params.l0 if self.config.min_height is None else self.config.min_height)
        variant = self.config.variant
        m = variant.edge_margin
        self.node_valid = StateValidity(self.valid.box.shrunk(m * lyapunov.s1, m * lyapunov.s2),
                                        self.valid.min_height + m * lyapunov.s2) if m > 0 else self.valid
        scale = math.sqrt(variant.roa_scale)
        self.deltas = (lyapunov.deltas[0] * scale, lyapunov.deltas[1] * scale)
        self.propagator = propagator or Propagator(params)
        self.controls = PolicyControlSampler(policy)
        self.uniform = UniformSampler(self.config.box)

    # -- the pieces of Algorithm 1 -------------------------------------------------
    def choose_fixed_point(self, x_near, x_rand, rng: np.random.Generator) -> tuple[float, float] | None:
        """NEW_FIXED_POINT towards x_rand; resampled (a bounded number of times) while it is not valid."""
        x_fixed = new_fixed_point(x_near, x_rand, self.deltas)
        for _ in range(MAX_RESAMPLES):
            if self.valid(x_fixed):
                return x_fixed
            x_fixed = new_fixed_point(x_near, self.uniform.sample(rng), self.deltas)
        return x_fixed if self.valid(x_fixed) else None

    def step(self, x, u) -> tuple[float, float] | None:
        """SIMULATION: the next apex state, or None when the step fails or lands on an invalid state."""
        nxt, status = self.propagator.propagate(x, u)
        if status != StepStatus.OK or not self.node_valid(nxt):
            return None
        return nxt

    def extend(self, tree: Tree, parent: int, x_fixed) -> int | None:
        """Add the node the policy's step from `parent` towards x_fixed reaches; None when rejected."""
        x = tree.state(parent)
        u = self.controls.select(x_fixed, x)
        x_new = self.step(x, u)
        if x_new is None:
            return None
        if self.config.max_step_v is not None and self.lyapunov.at(x_new, x_fixed) > self.config.max_step_v:
            return None  # the step would leave its own funnel
        return tree.add(x_new, parent, tuple(x_fixed), u)

    # -- the loop --------------------------------------------------------------------
    def plan(self, start, goal, *, seed: int = 0, termination: Termination | None = None,
             include_tree: bool = True) -> PlanResult:
        t0 = time.perf_counter()
        term = termination or Termination()
        start, goal = (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))
        region = GoalRegion(goal, self.lyapunov, self.config.goal_v)
        if not self.valid(start):
            return self._result(PlanStatus.INVALID_START, None, None, region, t0, 0, include_tree)
        if not self.valid(goal):
            return self._result(PlanStatus.INVALID_GOAL, None, None, region, t0, 0, include_tree)
        variant = self.config.variant
        sampler = GoalBiasedSampler(self.uniform, goal, variant.goal_bias) if variant.goal_bias > 0 else self.uniform
        rng = np.random.default_rng(seed)
        tree = Tree(min(term.max_nodes + 1, 4096))
        tree.add(start, -1)
        if region.reached(start):
            return self._result(PlanStatus.FOUND, tree, 0, region, t0, 0, include_tree)
        term.start()
        if variant.goal_step and region.v(start) <= variant.roa_scale * self.lyapunov.c:
            last = self.extend(tree, 0, goal)  # the start is inside the goal's funnel already
            if last is not None and region.reached(tree.state(last)):
                return self._result(PlanStatus.FOUND, tree, last, region, t0, 0, include_tree)
        status, iterations = PlanStatus.NO_PATH, 0
        while iterations < term.max_iterations:
            if term.out_of_time():
                status = PlanStatus.TIME_BUDGET_EXCEEDED
                break
            iterations += 1
            x_rand = sampler.sample(rng)
            near = tree.nearest(x_rand)
            x_fixed = self.choose_fixed_point(tree.state(near), x_rand, rng)
            if x_fixed is None:
                continue
            node = self.extend(tree, near, x_fixed)
            if node is None:
                continue
            if region.reached(tree.state(node)):
                if variant.finish_on_goal and not term.tree_full(tree.size):
                    last = self.extend(tree, node, goal)  # land on the goal's own cycle
                    if last is not None and region.reached(tree.state(last)):
                        node = last  # (else the plan ends where it reached the goal region)
                return self._result(PlanStatus.FOUND, tree, node, region, t0, iterations, include_tree)
            if term.tree_full(tree.size):
                break
            if variant.goal_step and region.v(tree.state(node)) <= variant.roa_scale * self.lyapunov.c:
                # inside the goal's region of attraction: try the step onto its limit cycle
                last = self.extend(tree, node, goal)
                if last is not None and region.reached(tree.state(last)):
                    return self._result(PlanStatus.FOUND, tree, last, region, t0, iterations, include_tree)
                if term.tree_full(tree.size):
                    break
        return self._result(status, tree, None, region, t0, iterations, include_tree)

    def _result(self, status: PlanStatus, tree: Tree | None, node: int | None, region: GoalRegion, t0: float,
                iterations: int, include_tree: bool) -> PlanResult:
        steps: list[PlanStep] = []
        closest = None
        if tree is not None:
            if node is None:  # not found: report the node closest to the goal
                vs = [region.v(tree.state(i)) for i in range(tree.size)]
                c = int(np.argmin(vs))
                closest = ClosestNode(state=tree.state(c), v_goal=vs[c], n_steps=len(tree.path_to(c)) - 1, index=c)
            else:
                idx = tree.path_to(node)
                for a, b in zip(idx, idx[1:]):
                    fp, nxt = tree.fixed_point[b], tree.state(b)
                    steps.append(PlanStep(state=tree.state(a), fixed_point=fp, control=tree.control[b], next_state=nxt,
                                          v_next=self.lyapunov.at(nxt, fp), v_goal=region.v(nxt)))
        return PlanResult(
            found=status == PlanStatus.FOUND, status=status.value, message=status.message, n_steps=len(steps),
            tree_size=tree.size if tree is not None else 0, iterations=iterations,
            policy_id=getattr(self.policy, "policy_id", None), planner=self.config.planner,
            elapsed_ms=(time.perf_counter() - t0) * 1e3, steps=steps,
            largest_step_v=max((s.v_next for s in steps), default=None), closest=closest,
            tree=tree.nodes() if include_tree and tree is not None else None)
