"""Plans on a terrain (issue 32): the same planners (rrt, rrt-goal, rrt-robust, sst) composing the same funnels,
their state gaining X and their steps the terrain's (terrain_space.py says what a node, its relative state,
its validity and the goal are).

Each planner of the registry (planners.py) is built as on flat ground, then made its terrain version
(`on_terrain`): the same composition (goal bias, funnel scale, goal connection, margin, objective) with the
terrain's pieces: the tree of (xdot, y_rel, X) nodes, RANDOM_STATE with X, the foothold-aware SELECT_INPUT, the
terrain's step, the goal beyond goal_x. The finishing step onto the goal's cycle (rrt-goal's connection) goes
on along that cycle while the gait is reached short of goal_x: every step of it a node aimed at the goal's
own fixed point, until one lands beyond goal_x (a steady gait carried over the ground by its own funnel).

Without a goal position, on the terrain `flat`, every planner grows the flat planner's tree and answers its
plan (the same samples from the same rng, the same controls, the same steps): tests check it.

A terrain planner holds one plan's start while it runs (as the use case builds one per request).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from pydantic import Field

from service.planning.goal import FINISH_TRIES, within_goal
from service.planning.planner import PlanData, Planner
from service.planning.planners import PlannerConfig, build_planner
from service.planning.result import ClosestNode, PlanResult, PlanStep
from service.planning.rrt import RRT
from service.planning.sst import SST, SSTData, Witnesses
from service.planning.status import PlanStatus
from service.planning.terrain_space import (X_AHEAD_LEGS, X_UNIT_LEGS, TerrainGoalRegion, TerrainPrunedTree, TerrainSampler,
                                            TerrainTask, TerrainTree, TerrainTreeNode, relative_start)
from service.planning.terrain_steering import blocked_start, terrain_step, terrain_steps
from service.planning.termination import Termination
from workers.footholds import MARGIN_L0, Footholds
from workers.model.robot import PAPER, Robot
from workers.model.terrain import Terrain
from workers.model.terrain_step import TerrainPropagator

#: Extensions in a row that added no node before a step may fall back on the footholds (TerrainPlanning.stalled).
STALL_EXTENSIONS = 60


class TerrainPlanStep(PlanStep):
    state: tuple[float, float, float] = Field(description="apex state (X m, xdot m/s, Y m) the step starts from")
    relative_state: tuple[float, float] = Field(description="(xdot, Y - h) relative to the step's foothold: the "
                                                "flat state its stance starts from")
    foothold: tuple[float, float] = Field(description="(x, h) where the toe touched down (m)")
    next_state: tuple[float, float, float] = Field(description="the next apex (X', xdot', Y') under the fast model")
    next_relative: tuple[float, float] = Field(description="(xdot', Y' - h): the next apex relative to the foothold, "
                                               "the node's relative state (its funnel and validity are measured there)")


class TerrainClosestNode(ClosestNode):
    state: tuple[float, float, float] = Field(description="(X, xdot, Y)")
    short_of_goal_x: float | None = Field(None, description="how far its X is short of goal_x (m; 0 beyond it): with "
                                          "a goal position the closest node is the one farthest along X")
    relative_state: tuple[float, float] | None = Field(None, description="(xdot, Y - h) relative to the foothold "
                                                       "that reached it: what its V from the goal gait measures")


class TerrainPlanResult(PlanResult):
    steps: list[TerrainPlanStep]
    closest: TerrainClosestNode | None = None
    tree: list[TerrainTreeNode] | None = None
    goal_x: float | None = Field(None, description="the goal gait is reached at X >= goal_x (None: anywhere)")
    terrain: str | None = Field(None, description="the stored terrain's name (GET /terrains/{terrain_id}): a "
                                "preset's or one's added with a name, also when its segments were sent inline; null "
                                "when it has none")


class TerrainPlanning:
    """The terrain's pieces over a Planner (mixed in before RRT or SST)."""

    task: TerrainTask
    blocked: str | None = None  # why no step can leave the start (stuck), for the answer's advice
    _failed: int = 0

    # -- the space's shape -----------------------------------------------------------
    def plan(self, start, goal, *, seed: int = 0, termination: Termination | None = None,
             include_tree: bool = True) -> TerrainPlanResult:
        """From the apex (X, xdot, Y) to the goal gait (xdot, y) beyond task.goal_x."""
        if len(start) != 3:
            raise ValueError(f"a start on a terrain is (X, xdot, Y), got {tuple(start)!r}")
        self.blocked = None  # (stuck() sets it; a plan ending before it must not show an earlier plan's)
        self._failed = 0  # extensions in a row that added no node (stalled(): when the fallback steering may step)
        state, h0 = relative_start(self.task, start)
        self._start = (tuple(float(v) for v in start), h0)
        term = termination or Termination()
        self._max_size = term.max_nodes + 1
        if not math.isfinite(h0):  # no ground under the start: nothing to measure its height from
            data = self.create_data(start=state, goal=(float(goal[0]), float(goal[1])), region=self.goal_region(goal),
                                    term=term, include_tree=include_tree, sampler=self.state_sampler(goal),
                                    rng=np.random.default_rng(seed))
            return self.result(data, PlanStatus.INVALID_START)
        return Planner.plan(self, state, goal, seed=seed, termination=term, include_tree=include_tree)

    def planning_state(self, start) -> tuple:
        return tuple(float(v) for v in start)

    def goal_region(self, goal) -> TerrainGoalRegion:
        return TerrainGoalRegion(goal, self.si.lyapunov, self.goal_v, self.task.goal_x)

    def state_sampler(self, goal):
        gx = self.task.goal_x
        x_range = None if gx is None else (self._start[0][0], gx + X_AHEAD_LEGS * self.task.x_unit)
        uniform = TerrainSampler(self.placement.uniform, x_range)
        if self.goal_bias <= 0:
            return uniform
        from service.planning.sampling import GoalBiasedSampler

        target = tuple(goal) if gx is None else (goal[0], goal[1], x_range[1])
        return GoalBiasedSampler(uniform, target, self.goal_bias)

    def x_weight(self) -> float:
        """NEAREST's weight of X, per metre in the paper's units: 0 without a goal position."""
        return 0.0 if self.task.goal_x is None else self.si.to_paper[1] / self.task.x_unit

    def new_tree(self, capacity: int) -> TerrainTree:
        start, h0 = self._start
        return TerrainTree(capacity, self.si.to_paper, start, h0, self.x_weight())

    # -- the pieces ------------------------------------------------------------------
    def stuck(self, data) -> bool:
        """No step leaves the start because of the ground (blocked_start): its reason kept for the advice."""
        self.blocked = blocked_start(self.si, self.task, self._start[0])
        return self.blocked is not None

    def added(self, tree, parent: int, node: int) -> None:
        """A node the goal connection added (SST costs it)."""

    def _valid_node(self, state, region) -> bool:
        si = self.si
        if si.node_validity(state):
            return True
        return si.margin_spares_goal and si.validity(state) and region is not None and region.reached(state)

    def stalled(self) -> bool:
        """Whether the tree has stalled: STALL_EXTENSIONS extensions in a row added no node. Only then may a step
        fall back on the footholds (terrain_steering.py): a fallback step holds an angle the follower's own law
        does not choose there, so a plan made of them is harder to follow (bench.terrain: with the fallback at
        every failed step, plan-feedback 1,103 -> 632 of 4,400 trials); a tree held up by the ground stalls."""
        return self._failed >= STALL_EXTENSIONS

    def extend(self, tree, parent: int, x_fixed, region=None) -> int | None:
        """The first of terrain_steps' edges whose child is valid (the policy's step, or where the tree has
        stalled and the ground failed it, a fallback onto the footholds)."""
        for e in terrain_steps(self.si, self.task, tree, parent, x_fixed, fallback=self.stalled()):
            if self._valid_node(e.state, region) and self.si.edge_valid(e.relative, x_fixed):
                self._failed = 0
                return tree.add(e.state, parent, tuple(x_fixed), e.control, e.outcome, Y=e.apex[2],
                                h_ref=e.foothold[1], foothold=e.foothold)
        self._failed += 1
        return None

    def step_onto_goal(self, tree, node: int, region, tries: int = FINISH_TRIES) -> int | None:
        """The finishing step (Planner.step_onto_goal's, on the terrain), and while the gait is reached short of
        goal_x, steps along the goal's cycle from each node it lands on (each a node; the tree's room bounds them),
        until one lands beyond goal_x; None when none does."""
        goal = region.goal
        while True:
            target, landed_node = goal, None
            for _ in range(tries):
                e = terrain_step(self.si, self.task, tree, node, target, fallback=self.stalled())
                if e is None:
                    return None
                if region.v(e.state) <= region.threshold:
                    beyond = region.reached(e.state)
                    ok = self.si.validity(e.state) if beyond else self.si.node_validity(e.state)
                    if not (ok and self.si.edge_valid(e.relative, target)):
                        return None
                    landed_node = tree.add(e.state, node, tuple(target), e.control, e.outcome, Y=e.apex[2],
                                           h_ref=e.foothold[1], foothold=e.foothold)
                    self.added(tree, node, landed_node)
                    if beyond:
                        return landed_node
                    break
                landed = e.relative
                target = within_goal(region, (target[0] - (landed[0] - goal[0]), target[1] - (landed[1] - goal[1])))
                if not self.si.validity(target):
                    return None
            if landed_node is None or tree.count() >= self._max_size:
                return None
            node = landed_node

    # -- the answer ------------------------------------------------------------------
    def result(self, data: PlanData, status: PlanStatus) -> TerrainPlanResult:
        tree, node, region = data.tree, data.node, data.region
        # the counts, status and timing as every planner reports them; the steps and the tree are the terrain's
        flat = Planner.result(self, replace(data, tree=None, node=None), status)
        fields = {k: getattr(flat, k) for k in PlanResult.model_fields}
        fields["tree_size"] = tree.count() if tree is not None else 0
        steps, closest = [], None
        if tree is not None:
            if node is None:
                closest = self.closest(tree, region)
            else:
                steps = self.steps_to(tree, node, region)
        found = fields["found"]
        if self.blocked:
            fields["message"] = ("no step can leave the start: the ground ahead is out of its reach (the advice says "
                                 "why)")
        fields.update(steps=steps, n_steps=len(steps), closest=closest,
                      largest_step_v=max((s.v_next for s in steps), default=None),
                      energy_j=sum(s.energy_j for s in steps) if found else None,
                      distance_m=sum(s.distance_m for s in steps) if found else None,
                      extrapolated_steps=self.extrapolated(steps) if found else None,
                      tree=tree.nodes() if data.include_tree and tree is not None else None)
        return TerrainPlanResult(**fields, goal_x=self.task.goal_x, terrain=self.task.terrain.name or None)

    def closest(self, tree, region) -> TerrainClosestNode:
        """The node nearest the goal: with a goal position the one farthest along X short of it (all beyond it
        alike), then the lowest V from the goal gait; without one the lowest V."""
        gx = self.task.goal_x
        alive = [i for i in range(tree.size) if tree.alive(i)]
        vs = {i: region.v(tree.state(i)) for i in alive}
        short = {i: 0.0 if gx is None else max(gx - tree.apex(i)[0], 0.0) for i in alive}
        c = min(alive, key=lambda i: (short[i], vs[i]))
        return TerrainClosestNode(state=tree.apex(c), v_goal=vs[c], n_steps=len(tree.path_to(c)) - 1, index=c,
                                  short_of_goal_x=None if gx is None else short[c],
                                  relative_state=(float(tree.states[c, 0]), float(tree.states[c, 1])))

    def steps_to(self, tree, node: int, region) -> list[TerrainPlanStep]:
        L = self.si.lyapunov
        out = []
        idx = tree.path_to(node)
        for a, b in zip(idx, idx[1:]):
            fp, step = tree.fixed_point[b], tree.outcome[b]
            rel_next = (float(tree.states[b, 0]), float(tree.states[b, 1]))
            X, xdot, Y = tree.apex(a)
            h = tree.foothold[b][1]
            out.append(TerrainPlanStep(state=(X, xdot, Y), relative_state=(xdot, Y - h), foothold=tree.foothold[b],
                                       fixed_point=fp, control=tree.control[b], next_state=tree.apex(b),
                                       next_relative=rel_next, v_next=L.at(rel_next, fp), v_goal=region.v(rel_next),
                                       funnel_level=self.level(fp), mcot=step.mcot, distance_m=step.distance,
                                       energy_j=step.energy, extrapolated=self.is_extrapolated(fp)))
        return out


class TerrainRRT(TerrainPlanning, RRT):
    """Algorithm 1 (and its compositions) on a terrain."""


class TerrainSST(TerrainPlanning, SST):
    """SST on a terrain: BEST_NEAR and the witnesses measure X too (in ellipse units of task.x_unit)."""

    def x_unit_inverse(self) -> float:
        return 0.0 if self.task.goal_x is None else 1.0 / self.task.x_unit

    def create_data(self, **fields) -> SSTData:
        self._unit = np.array([1.0 / self.si.lyapunov.s1, 1.0 / self.si.lyapunov.s2, self.x_unit_inverse()])
        data = SSTData(**fields, witnesses=Witnesses(dim=3))
        data.witnesses.add(np.asarray(data.start) * self._unit, 0)
        return data

    def new_tree(self, capacity: int) -> TerrainPrunedTree:
        start, h0 = self._start
        return TerrainPrunedTree(capacity, self.si.to_paper, start, h0, self.x_weight())

    def best_near(self, tree, x, bound: float):
        if len(x) < 3:  # no goal position: the flat sample, X not measured (its unit is 0)
            x = (x[0], x[1], 0.0)
        return SST.best_near(self, tree, x, bound)

    def added(self, tree, parent: int, node: int) -> None:
        self.grown(tree, parent, node)

    def onto_goal(self, data: SSTData, node: int) -> int | None:
        return self.step_onto_goal(data.tree, node, data.region)  # each node it adds is costed (added)


def on_terrain(planner: Planner, task: TerrainTask) -> TerrainRRT | TerrainSST:
    """The terrain version of a planner built as on flat ground: the same composition (its settings carried over)
    with the terrain's pieces."""
    cls = TerrainSST if isinstance(planner, SST) else TerrainRRT if isinstance(planner, RRT) else None
    if cls is None:
        raise ValueError(f"the {planner.name} planner has no terrain version")
    out = object.__new__(cls)
    out.__dict__.update(planner.__dict__)
    out.task = task
    return out


def build_terrain_planner(policy, config: PlannerConfig | None, terrain: Terrain, *, goal_x: float | None = None,
                          robot: Robot = PAPER, controls=None, propagator=None) -> TerrainRRT | TerrainSST:
    """The configured planner (build_planner) on `terrain`, its steps the TerrainPropagator over its space's flat
    propagator (or over `propagator`), the goal gait reached beyond goal_x."""
    planner = build_planner(policy, config, robot=robot, controls=controls, propagator=propagator)
    prop = TerrainPropagator(planner.si.propagator, terrain)
    footholds = Footholds(terrain, MARGIN_L0 * robot.params.l0, tuple(robot.theta), prop.params)
    task = TerrainTask(terrain, prop, goal_x, x_unit=robot.params.l0 * X_UNIT_LEGS, footholds=footholds)
    return on_terrain(planner, task)
