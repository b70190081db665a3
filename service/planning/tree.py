"""The planners' trees: nodes in insertion order, each with the step that reached it (Tree), and the tree
whose nodes carry a cost and can be pruned (PrunedTree, SST's)."""

from __future__ import annotations

import numpy as np

from service.planning.result import TreeNode
from workers.model import StepOutcome


def nearest_neighbor(states: np.ndarray, x, to_paper: tuple[float, float] = (1.0, 1.0)) -> int:
    """NEAREST_NEIGHBOR: index of the row of `states` closest to x (Euclidean in (xdot, y), as the paper; for
    another robot in its states mapped onto the paper's hopper, `to_paper` = (speed, length) factors, so that a
    dynamically similar robot finds the same neighbour)."""
    d = (states[:, 0] - x[0]) * to_paper[0]
    e = (states[:, 1] - x[1]) * to_paper[1]
    return int(np.argmin(d * d + e * e))


class Tree:
    """Nodes in insertion order (node 0 is the start); grows as needed, so it cannot overflow."""

    def __init__(self, capacity: int = 64, to_paper: tuple[float, float] = (1.0, 1.0)):
        self.to_paper = to_paper  # the metric of nearest(): SpaceInformation.to_paper
        self.states = np.empty((max(capacity, 1), 2))
        self.parent: list[int] = []
        self.fixed_point: list[tuple[float, float] | None] = []
        self.control: list[tuple[float, float, float] | None] = []
        self.outcome: list[StepOutcome | None] = []  # of the step from the parent (its MCOT, distance, energy)
        self.size = 0

    def add(self, state, parent: int, fixed_point=None, control=None, outcome: StepOutcome | None = None) -> int:
        if self.size == len(self.states):
            self.states = np.concatenate([self.states, np.empty_like(self.states)])
        self.states[self.size] = state
        self.parent.append(parent)
        self.fixed_point.append(fixed_point)
        self.control.append(control)
        self.outcome.append(outcome)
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
        return nearest_neighbor(self.states[:self.size], x, self.to_paper)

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


class PrunedTree(Tree):
    """A tree whose nodes carry a cost and can be made inactive and removed (SST's pruning)."""

    def __init__(self, capacity: int = 64, to_paper: tuple[float, float] = (1.0, 1.0)):
        super().__init__(capacity, to_paper)
        # arrays, not lists: BEST_NEAR reads them whole every iteration
        self.cost = np.zeros(len(self.states))
        self.active = np.zeros(len(self.states), dtype=bool)
        self.removed: list[bool] = []
        self.children: list[int] = []
        self.n_removed = 0

    def add(self, state, parent: int, fixed_point=None, control=None, outcome: StepOutcome | None = None) -> int:
        i = super().add(state, parent, fixed_point, control, outcome)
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

    def prune_up(self, i: int, protected: set) -> None:
        """Remove node i if it is an inactive leaf, then its parent if that became one, up the tree (never the
        start, nor a node in `protected`: the best plan's)."""
        while i > 0 and not self.active[i] and self.children[i] == 0 and not self.removed[i] and i not in protected:
            parent = self.parent[i]
            self.remove(i)
            i = parent

    def nodes(self) -> list[TreeNode]:
        """The nodes still in the tree, renumbered (a removed node's parent is never a kept node's)."""
        keep = [i for i in range(self.size) if not self.removed[i]]
        new = {old: k for k, old in enumerate(keep)}
        return [TreeNode(state=self.state(i), parent=new.get(self.parent[i], -1), fixed_point=self.fixed_point[i],
                         control=self.control[i]) for i in keep]
