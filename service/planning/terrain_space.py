"""The planning space on a terrain (issue 32): the tree's state gains X, its steps are the terrain's.

A node is an apex (X, xdot, Y) on a terrain. The funnels and the policy are the flat gait's, (xdot, y) relative
to the ground, so each node also holds its **relative apex state** (xdot, y_rel), y_rel = Y - h_ref, where
h_ref is the height of the foothold of the stance that reached the apex (the ground the body just left; the
start's is the ground under its X). That is the flat model's own next state of the step that reached it, so
a step's funnel test V(x_new; x_fixed) is exactly the flat one, always defined (over a gap too), and on the
terrain `flat` (h = 0) every node is the flat planner's. The tree's state is (xdot, y_rel, X): what
NEAREST_NEIGHBOR, NEW_FIXED_POINT, the goal region and SST's witnesses measure.

- A node is valid when its step touched down on ground (not tripped, not missed, not toe below ground), the
  flat step on that foothold completed, its relative apex state is valid (the space's validity: the
  box, above l0, with the planner's margin), and the **stance** its step started from, (xdot, Y - h) of the
  parent's apex over the foothold it landed on, is a valid state too (the box, above l0): the state the
  policy chose the control at and the flat step ran from, the policy's and the funnel's domain. Going down
  a step of Delta, the stance is Delta higher than the parent node; going up, Delta lower.
- SELECT_INPUT and SIMULATION on a terrain, and why a start no step leaves is stuck: terrain_steering.py.
- The goal: the goal gait reached beyond goal_x, X >= goal_x and V((xdot, y_rel); goal) <= goal_v.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from service.planning.goal import GoalRegion
from service.planning.result import TreeNode
from service.planning.sampling import UniformSampler
from service.planning.tree import PrunedTree, Tree, nearest_neighbor
from workers.footholds import Footholds
from workers.model.terrain import Terrain
from workers.model.terrain_step import TerrainPropagator

#: One unit of progress in X, in leg lengths: NEAREST_NEIGHBOR weighs a difference of this many leg lengths in X
#: as one m/s of speed (or one leg length of apex height); SST's ellipse unit in X is this many leg lengths too.
X_UNIT_LEGS = 1.0
#: RANDOM_STATE draws X up to this many leg lengths beyond goal_x (the tree explores past it).
X_AHEAD_LEGS = 2.0


@dataclass(frozen=True)
class TerrainTask:
    """What a terrain plan adds to a flat one: the ground, the goal position (None: the goal gait anywhere),
    the propagator that steps over the ground and the unit of progress in X (m)."""

    terrain: Terrain
    propagator: TerrainPropagator
    goal_x: float | None = None
    x_unit: float = X_UNIT_LEGS  # m (X_UNIT_LEGS leg lengths)
    footholds: Footholds | None = None  # the admissible touchdown angles (None: no fallback steering)

    def ground_under(self, X: float) -> float:
        """The ground's height under X (NaN over a gap)."""
        return float(self.terrain.height_at(X))


@dataclass(frozen=True)
class TerrainGoalRegion(GoalRegion):
    """The goal gait beyond goal_x: V((xdot, y_rel); goal) <= threshold and X >= goal_x. A 2-state (a fixed
    point: a gait, nowhere in particular) is tested on V alone."""

    goal_x: float | None = None

    def reached(self, x) -> bool:
        beyond = self.goal_x is None or len(x) < 3 or x[2] >= self.goal_x
        return beyond and self.v(x) <= self.threshold


@dataclass(frozen=True)
class TerrainSampler:
    """RANDOM_STATE with X: (xdot, y) uniform in the box and X uniform in x_range. Without a goal position
    (x_range None) the flat sample (xdot, y), drawing from the rng exactly as the flat planner does."""

    inner: UniformSampler
    x_range: tuple[float, float] | None

    def sample(self, rng: np.random.Generator) -> tuple:
        xy = self.inner.sample(rng)
        return xy if self.x_range is None else (xy[0], xy[1], float(rng.uniform(*self.x_range)))


class TerrainTreeNode(TreeNode):
    state: tuple[float, float, float]  # (X, xdot, Y)
    foothold: tuple[float, float] | None = None  # (x, h) of the stance that reached it (None: the start)


class TerrainTreeMixin:
    """The tree's columns on a terrain: states (xdot, y_rel, X) as the planner measures them, and per node its
    absolute apex height Y, the height h_ref its y_rel is measured from and the foothold that reached it."""

    def _init_terrain(self, start_abs, h0: float, x_weight: float) -> None:
        self.states = np.empty((len(self.states), 3))
        self.x_weight = x_weight  # NEAREST's weight of X (per metre, in the paper's units; 0: X not measured)
        self.Y: list[float] = []
        self.h_ref: list[float] = []
        self.foothold: list[tuple[float, float] | None] = []
        self._start = (float(start_abs[0]), float(start_abs[2]), float(h0))

    def add(self, state, parent: int, fixed_point=None, control=None, outcome=None, *, Y: float | None = None,
            h_ref: float | None = None, foothold=None) -> int:
        if parent == -1:  # the start: the planner's own call (Planner.plan) gives its tree state only
            _, Y, h_ref = self._start
        i = super().add(state, parent, fixed_point, control, outcome)
        self.Y.append(float(Y))
        self.h_ref.append(float(h_ref))
        self.foothold.append(None if foothold is None else (float(foothold[0]), float(foothold[1])))
        return i

    def state(self, i: int) -> tuple[float, float, float]:
        return (float(self.states[i, 0]), float(self.states[i, 1]), float(self.states[i, 2]))

    def apex(self, i: int) -> tuple[float, float, float]:
        """(X, xdot, Y) of node i."""
        return (float(self.states[i, 2]), float(self.states[i, 0]), self.Y[i])

    def nearest(self, x) -> int:
        n = self.size
        if len(x) < 3 or self.x_weight == 0.0:
            return nearest_neighbor(self.states[:n], x, self.to_paper)
        d = (self.states[:n, 0] - x[0]) * self.to_paper[0]
        e = (self.states[:n, 1] - x[1]) * self.to_paper[1]
        f = (self.states[:n, 2] - x[2]) * self.x_weight
        return int(np.argmin(d * d + e * e + f * f))

    def terrain_nodes(self, keep) -> list[TerrainTreeNode]:
        new = {old: k for k, old in enumerate(keep)}
        return [TerrainTreeNode(state=self.apex(i), parent=new.get(self.parent[i], -1), fixed_point=self.fixed_point[i],
                                control=self.control[i], foothold=self.foothold[i]) for i in keep]


class TerrainTree(TerrainTreeMixin, Tree):
    def __init__(self, capacity, to_paper, start_abs, h0, x_weight):
        Tree.__init__(self, capacity, to_paper)
        self._init_terrain(start_abs, h0, x_weight)

    def nodes(self) -> list[TerrainTreeNode]:
        return self.terrain_nodes(range(self.size))


class TerrainPrunedTree(TerrainTreeMixin, PrunedTree):
    def __init__(self, capacity, to_paper, start_abs, h0, x_weight):
        PrunedTree.__init__(self, capacity, to_paper)
        self._init_terrain(start_abs, h0, x_weight)

    def nodes(self) -> list[TerrainTreeNode]:
        return self.terrain_nodes([i for i in range(self.size) if not self.removed[i]])


def relative_start(task: TerrainTask, start) -> tuple[tuple[float, float, float], float]:
    """The tree state (xdot, Y - h(X), X) of a start (X, xdot, Y) and its ground h(X) (NaN over a gap)."""
    X, xdot, Y = (float(v) for v in start)
    h = task.ground_under(X)
    return (xdot, Y - h if math.isfinite(h) else math.nan, X), h
