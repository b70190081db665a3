"""Algorithm 1 of the paper: an RRT whose edges are one-step transitions between limit cycles.

Each iteration: RANDOM_STATE (a state sampler); NEAREST_NEIGHBOR in the tree (Euclidean);
NEW_FIXED_POINT = x_near + (d_xdot cos phi, d_y sin phi) towards the sample, so x_near sits on
the boundary of the new fixed point's funnel; SELECT_INPUT (the space's control sampler: the
policy); SIMULATION (the space's propagator). Nodes whose step fails or that are not valid states
are rejected. It stops when a plan is composed of funnels to the goal (a node in the goal region whose step's
fixed point lies in it too: a landing there on another fixed point's step only is followed by the finishing
step onto the goal's cycle, StepOntoGoal, or the search goes on), or when the termination condition says so.

The planner is a class over a SpaceInformation (space.py), as OMPL composes one; the named planners
(PLANNERS) are compositions of it with its parts:
- "rrt": the algorithm as published (uniform samples, funnels of the whole region of attraction);
- "rrt-goal": the goal as the sample with probability 0.2, and from any node inside the goal's
  region of attraction the step onto the goal's own limit cycle (StepOntoGoal);
- "rrt-robust": rrt-goal composing funnels at half the region (funnel_scale 0.5), nodes 0.9 ellipse
  units inside the valid states, and every plan finished with the step onto the goal's cycle.
A planner added later is a class or a composition beside these, not a flag inside them.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Literal, get_args

import numpy as np

from service.planning.goal import GOAL_V, GoalRegion
from service.planning.result import ClosestNode, PlanResult, PlanStep, TreeNode
from service.planning.sampling import GoalBiasedSampler, PolicyControlSampler, UniformSampler
from service.planning.space import (DEFAULT_BOX, AssumedFunnels, PlanningBox, SpaceInformation, StateValidity,
                                    VerifiedFunnels)
from service.planning.status import PlanStatus
from service.planning.termination import Termination
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov, StatePropagator, StepStatus, make_propagator
from workers.model.equations import step_energy

#: NEW_FIXED_POINT draws a new sample when the fixed point falls outside the valid states, at
#: most this many times per iteration (near the box's edge all of them can: then the iteration is rejected).
MAX_RESAMPLES = 32


#: The finishing step's tries: onto the goal's cycle, then onto fixed points inside the goal region moved
#: against the policy's miss (where it extrapolates, outside its table, it lands off the fixed point it aims at).
FINISH_TRIES = 4
#: ... those fixed points stay within this V of the goal: a controller that lands on the fixed point itself
#: (online) then ends well inside the goal region.
FINISH_V = 0.5 * GOAL_V


@dataclass(frozen=True)
class StepOntoGoal:
    """A goal connection: from a node inside the goal's funnel (V(x; goal) <= roa_scale c), try
    the policy's step onto the goal's own limit cycle. finish: a plan meant for execution ends on
    the goal's own cycle even where a step whose fixed point lies in the goal region reached it."""

    roa_scale: float = 1.0
    finish: bool = False

    def applies(self, v_goal: float, level: float) -> bool:
        """level: the goal's funnel (c assumed, or c* verified)."""
        return v_goal <= self.roa_scale * level


class Tree:
    """Nodes in insertion order (node 0 is the start); grows as needed, so it cannot overflow."""

    def __init__(self, capacity: int = 64):
        self.states = np.empty((max(capacity, 1), 2))
        self.parent: list[int] = []
        self.fixed_point: list[tuple[float, float] | None] = []
        self.control: list[tuple[float, float, float] | None] = []
        self.mcot: list[float | None] = []  # of the step from the parent
        self.distance: list[float | None] = []
        self.size = 0

    def add(self, state, parent: int, fixed_point=None, control=None, mcot=None, distance=None) -> int:
        if self.size == len(self.states):
            self.states = np.concatenate([self.states, np.empty_like(self.states)])
        self.states[self.size] = state
        self.parent.append(parent)
        self.fixed_point.append(fixed_point)
        self.control.append(control)
        self.mcot.append(mcot)
        self.distance.append(distance)
        self.size += 1
        return self.size - 1

    def alive(self, i: int) -> bool:
        """Whether node i is still in the tree (a planner that prunes, SST, removes nodes)."""
        return True

    def count(self) -> int:
        """Nodes in the tree now."""
        return self.size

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


def within_goal(region: GoalRegion, x) -> tuple[float, float]:
    """x moved towards the goal along the line between them until V(x; goal) <= FINISH_V."""
    v = region.v(x)
    if v <= FINISH_V:
        return (float(x[0]), float(x[1]))
    r = math.sqrt(FINISH_V / v)
    g = region.goal
    return (g[0] + r * (x[0] - g[0]), g[1] + r * (x[1] - g[1]))


def new_fixed_point(x_near, x_rand, deltas: tuple[float, float]) -> tuple[float, float]:
    """x_near + (d_xdot cos phi, d_y sin phi), phi = atan2(y_rand - y_near, xdot_rand - xdot_near)."""
    phi = math.atan2(x_rand[1] - x_near[1], x_rand[0] - x_near[0])
    return (x_near[0] + deltas[0] * math.cos(phi), x_near[1] + deltas[1] * math.sin(phi))


class RRT:
    """Algorithm 1 over a SpaceInformation. goal_bias: the share of samples that are the goal;
    funnel_scale: each new fixed point is placed so that x_near lies at V = funnel_scale (the paper: 1,
    on the region's boundary); goal_connection: a StepOntoGoal, or None (the paper)."""

    def __init__(self, si: SpaceInformation, *, name: str = "rrt", goal_bias: float = 0.0, funnel_scale: float = 1.0,
                 goal_connection: StepOntoGoal | None = None, goal_v: float = GOAL_V):
        self.si = si
        self.name = name
        self.goal_bias = float(goal_bias)
        self.funnel_scale = float(funnel_scale)
        self.goal_connection = goal_connection
        self.goal_v = goal_v
        scale = math.sqrt(funnel_scale)
        self.deltas = (si.lyapunov.deltas[0] * scale, si.lyapunov.deltas[1] * scale)
        # (s1, s2): one ellipse unit; verified funnels scale it by sqrt(funnel_scale c*) per fixed point
        self.base_deltas = (si.lyapunov.s1, si.lyapunov.s2)
        self.verified = not isinstance(si.funnels, AssumedFunnels)
        self.uniform = UniformSampler(si.box)

    # -- the pieces of Algorithm 1 -------------------------------------------------
    def choose_fixed_point(self, x_near, x_rand, rng: np.random.Generator, fraction: float | None = None
                           ) -> tuple[float, float] | None:
        """NEW_FIXED_POINT towards x_rand; resampled (a bounded number of times) while it is not valid.
        fraction: x_near at that fraction of funnel_scale (SST draws one per step); None: on the boundary."""
        valid = self.si.validity
        if self.verified:
            place = lambda x, towards: self.place(x, towards, fraction)  # noqa: E731
        else:
            root = 1.0 if fraction is None else math.sqrt(fraction)
            deltas = self.deltas if fraction is None else (self.deltas[0] * root, self.deltas[1] * root)
            place = lambda x, towards: new_fixed_point(x, towards, deltas)  # noqa: E731
        x_fixed = place(x_near, x_rand)
        for _ in range(MAX_RESAMPLES):
            if x_fixed is not None and valid(x_fixed):
                return x_fixed
            x_fixed = place(x_near, self.uniform.sample(rng))
        return x_fixed if x_fixed is not None and valid(x_fixed) else None

    def place(self, x_near, towards, fraction: float | None = None) -> tuple[float, float] | None:
        """NEW_FIXED_POINT on verified funnels: x_near on the boundary of funnel_scale x c* of the new fixed
        point. c* is looked up where x_near is, then where the point lands, shrinking until the level at the
        landing point covers x_near; None where no verified funnel is near."""
        funnels, level = self.si.funnels, self.si.funnels.level(x_near)
        funnel_scale = self.funnel_scale if fraction is None else self.funnel_scale * fraction
        for _ in range(4):
            if level <= 0.0:
                return None
            scale = math.sqrt(funnel_scale * level)
            x_fixed = new_fixed_point(x_near, towards, (self.base_deltas[0] * scale, self.base_deltas[1] * scale))
            there = funnels.level(x_fixed)
            if there >= level * (1.0 - 1e-12):
                return x_fixed
            level = there
        return None

    def level(self, x_fixed) -> float:
        """The level of x_fixed's funnel: c assumed, or c* verified."""
        return self.si.funnels.level(x_fixed)

    def extend(self, tree: Tree, parent: int, x_fixed, region: GoalRegion | None = None) -> int | None:
        """Add the node the control sampler's step from `parent` towards x_fixed reaches; None when rejected."""
        x = tree.state(parent)
        u = self.si.controls.select(x_fixed, x)
        x_new = self.si.step(x, u, region.reached if region is not None else None)
        if x_new is None or not self.si.edge_valid(x_new, x_fixed):
            return None
        prop = self.si.propagator
        return tree.add(x_new, parent, tuple(x_fixed), u, prop.last_mcot, prop.last_distance)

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

    def step_onto_goal(self, tree: Tree, node: int, region: GoalRegion, tries: int = FINISH_TRIES) -> int | None:
        """The finishing step from `node` (inside the goal's funnel): onto the goal's cycle, and where the
        policy's step misses the goal region, onto fixed points inside it moved against the miss (FINISH_TRIES
        in all, at most `tries`). The node of the step that lands in the goal region (only that one is added:
        it needs be valid, not inside the nodes' margin, as the goal the caller chose may not be), else None."""
        x, goal, target = tree.state(node), region.goal, region.goal
        prop = self.si.propagator
        for _ in range(tries):
            u = self.si.controls.select(target, x)
            landed, status = prop.propagate(x, u)
            if status != StepStatus.OK:
                return None
            if region.reached(landed):
                if not (self.si.validity(landed) and self.si.edge_valid(landed, target)):
                    return None
                return tree.add(landed, node, tuple(target), u, prop.last_mcot, prop.last_distance)
            target = within_goal(region, (target[0] - (landed[0] - goal[0]), target[1] - (landed[1] - goal[1])))
            if not self.si.validity(target):
                return None
        return None

    def _connects(self, tree: Tree, node: int, region: GoalRegion) -> bool:
        c = self.goal_connection
        return c is not None and c.applies(region.v(tree.state(node)), self.level(region.goal))

    # -- the loop --------------------------------------------------------------------
    def plan(self, start, goal, *, seed: int = 0, termination: Termination | None = None,
             include_tree: bool = True) -> PlanResult:
        t0 = time.perf_counter()
        term = termination or Termination()
        start, goal = (float(start[0]), float(start[1])), (float(goal[0]), float(goal[1]))
        region = GoalRegion(goal, self.si.lyapunov, self.goal_v)
        done = lambda status, tree, node, iterations: self._result(status, tree, node, region, t0, iterations,
                                                                    include_tree)
        if not self.si.validity(start):
            return done(PlanStatus.INVALID_START, None, None, 0)
        if not self.si.validity(goal):
            return done(PlanStatus.INVALID_GOAL, None, None, 0)
        sampler = GoalBiasedSampler(self.uniform, goal, self.goal_bias) if self.goal_bias > 0 else self.uniform
        rng = np.random.default_rng(seed)
        tree = Tree(min(term.max_nodes + 1, 4096))
        tree.add(start, -1)
        if region.reached(start):
            return done(PlanStatus.FOUND, tree, 0, 0)
        term.start()
        if self._connects(tree, 0, region):  # the start is inside the goal's funnel already
            last = self.step_onto_goal(tree, 0, region, tries=min(FINISH_TRIES, term.max_nodes))
            if last is not None:
                return done(PlanStatus.FOUND, tree, last, 0)
        status, iterations = PlanStatus.NO_PATH, 0
        while iterations < term.max_iterations:
            if term.out_of_time():
                status = PlanStatus.TIME_BUDGET_EXCEEDED
                break
            iterations += 1
            x_rand = sampler.sample(rng)
            near = tree.nearest(x_rand)
            x_fixed = self.choose_fixed_point(tree.state(near), x_rand, rng)
            node = self.extend(tree, near, x_fixed, region) if x_fixed is not None else None
            if node is None:
                continue
            if self.composed(tree, node, region):
                return done(PlanStatus.FOUND, tree, node, iterations)
            if term.tree_full(tree.size):
                break
            # a landing in the goal region on another fixed point's step is not a plan: the controller that
            # lands on that fixed point ends outside; the finishing step onto the goal's own funnel, or search on
            if region.reached(tree.state(node)) or self._connects(tree, node, region):
                room = term.max_nodes + 1 - tree.size
                last = self.step_onto_goal(tree, node, region, tries=min(FINISH_TRIES, room))
                if last is not None:
                    return done(PlanStatus.FOUND, tree, last, iterations)
                if term.tree_full(tree.size):
                    break
        return done(status, tree, None, iterations)

    def _result(self, status: PlanStatus, tree: Tree | None, node: int | None, region: GoalRegion, t0: float,
                iterations: int, include_tree: bool, extra: dict | None = None) -> PlanResult:
        steps: list[PlanStep] = []
        closest = None
        if tree is not None:
            if node is None:  # not found: report the node closest to the goal
                vs = [region.v(tree.state(i)) if tree.alive(i) else math.inf for i in range(tree.size)]
                c = int(np.argmin(vs))
                closest = ClosestNode(state=tree.state(c), v_goal=vs[c], n_steps=len(tree.path_to(c)) - 1, index=c)
            else:
                steps = self.steps_to(tree, node, region)
        return PlanResult(
            found=status == PlanStatus.FOUND, status=status.value, message=status.message, n_steps=len(steps),
            tree_size=tree.count() if tree is not None else 0, iterations=iterations,
            policy_id=getattr(self.si.controls, "policy_id", None), planner=self.name, funnels=self.si.funnels.name,
            elapsed_ms=(time.perf_counter() - t0) * 1e3, steps=steps,
            largest_step_v=max((s.v_next for s in steps), default=None), closest=closest,
            energy_j=sum(s.energy_j for s in steps) if status == PlanStatus.FOUND else None,
            distance_m=sum(s.distance_m for s in steps) if status == PlanStatus.FOUND else None,
            extrapolated_steps=self.extrapolated(steps) if status == PlanStatus.FOUND else None,
            tree=tree.nodes() if include_tree and tree is not None else None, **(extra or {}))

    def extrapolated(self, steps: list[PlanStep]) -> int | None:
        """How many steps aim at a fixed point outside the policy's training hull whose funnel is not verified."""
        hull = getattr(self.si.controls, "trained", None)
        if hull is None:
            return None
        return sum(not hull.contains(s.fixed_point) and not (self.verified and self.level(s.fixed_point) > 0)
                   for s in steps)

    def steps_to(self, tree: Tree, node: int, region: GoalRegion) -> list[PlanStep]:
        """The plan's steps from the start to `node`, each with its MCOT, distance and energy."""
        L, p = self.si.lyapunov, self.si.propagator.params
        steps = []
        idx = tree.path_to(node)
        for a, b in zip(idx, idx[1:]):
            fp, nxt = tree.fixed_point[b], tree.state(b)
            mcot, dist = tree.mcot[b], tree.distance[b]
            steps.append(PlanStep(state=tree.state(a), fixed_point=fp, control=tree.control[b], next_state=nxt,
                                  v_next=L.at(nxt, fp), v_goal=region.v(nxt), funnel_level=self.level(fp),
                                  mcot=mcot, distance_m=dist, energy_j=step_energy(mcot, p.m, p.g, dist)))
        return steps


# --------------------------------------------------------------------------- the named planners
def rrt(si: SpaceInformation, goal_v: float = GOAL_V) -> RRT:
    return RRT(si, name="rrt", goal_v=goal_v)


def rrt_goal(si: SpaceInformation, goal_v: float = GOAL_V) -> RRT:
    return RRT(si, name="rrt-goal", goal_bias=0.2, goal_connection=StepOntoGoal(), goal_v=goal_v)


#: rrt-robust's nodes keep this many ellipse units inside the valid states (measured at sigma 0.3, bench/robustness.py)
ROBUST_MARGIN = 0.9


def rrt_robust(si: SpaceInformation, goal_v: float = GOAL_V) -> RRT:
    # measured in bench/robustness.py: pushes of sigma = 0.3 at every apex
    return RRT(si.with_margin(ROBUST_MARGIN), name="rrt-robust", goal_bias=0.2, funnel_scale=0.5,
               goal_connection=StepOntoGoal(roa_scale=0.5, finish=True), goal_v=goal_v)


def sst(si: SpaceInformation, goal_v: float = GOAL_V, **options) -> RRT:
    from service.planning.sst import sst as compose  # sst.py builds on this module's RRT

    return compose(si, goal_v, **options)


PLANNERS: dict[str, Callable[..., RRT]] = {"rrt": rrt, "rrt-goal": rrt_goal, "rrt-robust": rrt_robust, "sst": sst}
DEFAULT_PLANNER = "rrt-goal"
#: The planner names, for request models and flags.
PlannerName = Literal["rrt", "rrt-goal", "rrt-robust", "sst"]
#: Options only SST takes (the others find a first plan and stop).
SST_OPTIONS = ("objective", "margin")
assert set(get_args(PlannerName)) == set(PLANNERS)


@dataclass(frozen=True)
class PlannerConfig:
    """What a request chooses of a planner: which composition, and the space's limits."""

    planner: str = DEFAULT_PLANNER
    box: PlanningBox = DEFAULT_BOX
    goal_v: float = GOAL_V
    min_height: float | None = None  # reject apex heights <= this (default l0)
    max_step_v: float | None = None  # reject an edge whose x_new lands at V(x_new; x_fixed) above this
    funnels: VerifiedFunnels | None = None  # the policy's verified levels c*; None: the assumed c
    # ellipse units every node keeps from the box's edges and the ground (rrt-robust: ROBUST_MARGIN): a push of
    # sigma at every apex leaves the valid states from a node at margin d with probability about P(N(0,1) > d / sigma)
    clearance: float | None = None
    objective: str | None = None  # sst: energy (default) or steps
    margin: bool = False  # sst: rrt-robust's funnel rules too (plans meant for execution)

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}")
        if self.planner != "sst" and (self.objective is not None or self.margin):
            raise ValueError("objective and margin are options of the sst planner (rrt-robust has the margin always)")


def build_planner(policy, config: PlannerConfig | None = None, *, params: HopperParams = DEFAULT_PARAMS,
                  lyapunov: OrbitalLyapunov = OrbitalLyapunov(), propagator: StatePropagator | None = None) -> RRT:
    """The configured planner over its parts: the box and ground, the policy as control sampler, the
    propagator (default: the fast model of `params`)."""
    config = config or PlannerConfig()
    valid = StateValidity(config.box, params.l0 if config.min_height is None else config.min_height)
    si = SpaceInformation(lyapunov=lyapunov, validity=valid, node_validity=valid,
                          propagator=propagator or make_propagator("fast", params),
                          controls=PolicyControlSampler(policy), max_step_v=config.max_step_v,
                          funnels=config.funnels or AssumedFunnels(lyapunov.c))
    options = {"objective": config.objective or "energy", "margin": config.margin} if config.planner == "sst" else {}
    planner = PLANNERS[config.planner](si, config.goal_v, **options)
    if config.clearance is not None:
        planner.si = planner.si.with_intermediate_margin(config.clearance)
    return planner
