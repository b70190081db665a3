"""Algorithm 1 of the paper: an RRT whose edges are one-step transitions between limit cycles.

Each iteration: RANDOM_STATE in the planning box; NEAREST_NEIGHBOR in the tree (Euclidean);
NEW_FIXED_POINT = x_near + (d_xdot cos phi, d_y sin phi) towards the sample, so x_near sits on
the boundary of the new fixed point's region of attraction; SELECT_INPUT = the policy at
(x_fixed, x_near); SIMULATION = the fast model. Nodes whose step fails or whose apex height is
<= l0 are rejected. It stops when V(x_new; x_goal) <= goal_v.

`planner="rrt"` is that algorithm. `planner="rrt-goal"` adds two things the paper's conclusion
asks for, to need fewer steps: the goal itself is drawn as the sample with probability
goal_bias, and a new node inside the goal's region of attraction (V <= c) tries the step
onto the goal's own limit cycle at once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from service.planning.status import PlanStatus
from service.planning.termination import Termination
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov
from workers.model import fast

PLANNERS = ("rrt", "rrt-goal")


@dataclass(frozen=True)
class PlanningBox:
    xdot: tuple[float, float] = (0.0, 7.0)
    y: tuple[float, float] = (1.0, 2.0)

    def contains(self, x) -> bool:
        return self.xdot[0] <= x[0] <= self.xdot[1] and self.y[0] <= x[1] <= self.y[1]


@dataclass
class PlannerConfig:
    planner: str = "rrt-goal"
    box: PlanningBox = field(default_factory=PlanningBox)
    goal_v: float = 0.1  # stop when V(x_new; x_goal) <= goal_v
    min_height: float | None = None  # reject apex heights <= this (default l0)
    goal_bias: float = 0.2  # rrt-goal only

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise ValueError(f"unknown planner {self.planner!r}; choose one of {', '.join(PLANNERS)}")


@dataclass
class Tree:
    """Nodes in insertion order; node 0 is the start."""

    states: np.ndarray  # (capacity, 2)
    parent: list[int]
    fixed_point: list[tuple[float, float] | None]
    control: list[tuple[float, float, float] | None]
    size: int = 0

    @classmethod
    def empty(cls, capacity: int) -> "Tree":
        return cls(np.empty((capacity, 2)), [], [], [])

    def add(self, state, parent: int, fixed_point, control) -> int:
        self.states[self.size] = state
        self.parent.append(parent)
        self.fixed_point.append(fixed_point)
        self.control.append(control)
        self.size += 1
        return self.size - 1

    def as_dicts(self) -> list[dict]:
        return [{"state": self.states[i].tolist(), "parent": self.parent[i], "fixed_point": self.fixed_point[i],
                 "control": self.control[i]} for i in range(self.size)]


def nearest_neighbor(states: np.ndarray, x) -> int:
    """Index of the tree node closest to x (Euclidean in (xdot, y), as the paper)."""
    d = states[:, 0] - x[0]
    e = states[:, 1] - x[1]
    return int(np.argmin(d * d + e * e))


def new_fixed_point(x_near, x_rand, deltas: tuple[float, float]) -> tuple[float, float]:
    """x_near + (d_xdot cos phi, d_y sin phi), phi = atan2(y_rand - y_near, xdot_rand - xdot_near)."""
    phi = math.atan2(x_rand[1] - x_near[1], x_rand[0] - x_near[0])
    return (x_near[0] + deltas[0] * math.cos(phi), x_near[1] + deltas[1] * math.sin(phi))


class RRTPlanner:
    def __init__(self, policy, params: HopperParams = DEFAULT_PARAMS, lyapunov: OrbitalLyapunov = OrbitalLyapunov(),
                 config: PlannerConfig | None = None):
        self.policy = policy
        self.params = params
        self.lyapunov = lyapunov
        self.config = config or PlannerConfig()
        self._p = params.as_tuple()
        self._out = np.empty(fast.N_OUT)

    # -- the pieces of Algorithm 1 -------------------------------------------------
    def valid_state(self, x) -> bool:
        h = self.params.l0 if self.config.min_height is None else self.config.min_height
        return bool(np.all(np.isfinite(x))) and self.config.box.contains(x) and x[1] > h

    def random_state(self, rng: np.random.Generator) -> tuple[float, float]:
        b = self.config.box
        return (rng.uniform(*b.xdot), rng.uniform(*b.y))

    def select_input(self, x_fixed, x_near) -> tuple[float, float, float]:
        u = self.policy(np.asarray(x_fixed, float), np.asarray(x_near, float))[0]
        return (float(u[0]), float(u[1]), float(u[2]))

    def simulate(self, x, u) -> tuple[float, float] | None:
        """One step of the fast model; None when it fails or lands at or below the height limit."""
        m, g, l0, k, eps, t_max = self._p
        status = fast.step_one(x[0], x[1], u[0], u[1], u[2], m, g, l0, k, eps, t_max, fast.DEFAULT_DT, self._out)
        if status != 0:
            return None
        nxt = (float(self._out[0]), float(self._out[1]))
        h = self.params.l0 if self.config.min_height is None else self.config.min_height
        return nxt if nxt[1] > h else None

    def v(self, x, x_i) -> float:
        return float(((x[0] - x_i[0]) / self.lyapunov.s1) ** 2 + ((x[1] - x_i[1]) / self.lyapunov.s2) ** 2)

    # -- the loop --------------------------------------------------------------------
    def plan(self, start, goal, *, seed: int = 0, termination: Termination | None = None,
             include_tree: bool = False) -> dict:
        t0 = time.perf_counter()
        term = termination or Termination()
        cfg = self.config
        start, goal = tuple(map(float, start)), tuple(map(float, goal))
        if not self.valid_state(start):
            return self._result(PlanStatus.INVALID_START, None, None, goal, t0, include_tree)
        if not self.valid_state(goal):
            return self._result(PlanStatus.INVALID_GOAL, None, None, goal, t0, include_tree)
        rng = np.random.default_rng(seed)
        tree = Tree.empty(term.max_nodes + 2)
        tree.add(start, -1, None, None)
        if self.v(start, goal) <= cfg.goal_v:
            return self._result(PlanStatus.FOUND, tree, 0, goal, t0, include_tree)
        deltas = self.lyapunov.deltas
        term.start()
        for _ in range(term.max_nodes):
            if term.out_of_time():
                return self._result(PlanStatus.TIMEOUT, tree, None, goal, t0, include_tree)
            if cfg.planner == "rrt-goal" and rng.uniform() < cfg.goal_bias:
                x_rand = goal
            else:
                x_rand = self.random_state(rng)
            near = nearest_neighbor(tree.states[:tree.size], x_rand)
            x_near = tuple(tree.states[near])
            x_fixed = new_fixed_point(x_near, x_rand, deltas)
            while not self.valid_state(x_fixed):  # resampled when outside the box
                x_rand = self.random_state(rng)
                x_fixed = new_fixed_point(x_near, x_rand, deltas)
            u = self.select_input(x_fixed, x_near)
            x_new = self.simulate(x_near, u)
            if x_new is None:
                continue  # rejected: the step failed or the apex is too low
            node = tree.add(x_new, near, x_fixed, u)
            if self.v(x_new, goal) <= cfg.goal_v:
                return self._result(PlanStatus.FOUND, tree, node, goal, t0, include_tree)
            if cfg.planner == "rrt-goal" and self.v(x_new, goal) <= self.lyapunov.c:
                # inside the goal's region of attraction: try the step onto its limit cycle
                u_goal = self.select_input(goal, x_new)
                x_goal_step = self.simulate(x_new, u_goal)
                if x_goal_step is not None:
                    last = tree.add(x_goal_step, node, goal, u_goal)
                    if self.v(x_goal_step, goal) <= cfg.goal_v:
                        return self._result(PlanStatus.FOUND, tree, last, goal, t0, include_tree)
        return self._result(PlanStatus.NO_PATH, tree, None, goal, t0, include_tree)

    def read_back(self, tree: Tree, node: int) -> list[int]:
        """Node indices from the start to `node`, following parents back from the goal."""
        path = []
        while node != -1:
            path.append(node)
            node = tree.parent[node]
        return path[::-1]

    def _result(self, status: PlanStatus, tree: Tree | None, node: int | None, goal, t0: float,
                include_tree: bool) -> dict:
        steps = []
        closest = None
        if tree is not None:
            if node is None:  # not found: report the closest node to the goal
                vs = [self.v(tree.states[i], goal) for i in range(tree.size)]
                node_c = int(np.argmin(vs))
                closest = {"state": tree.states[node_c].tolist(), "v_goal": vs[node_c],
                           "n_steps": len(self.read_back(tree, node_c)) - 1}
            else:
                idx = self.read_back(tree, node)
                for a, b in zip(idx, idx[1:]):
                    fp = tree.fixed_point[b]
                    nxt = tree.states[b]
                    steps.append({"state": tree.states[a].tolist(), "fixed_point": list(fp),
                                  "control": list(tree.control[b]), "next_state": nxt.tolist(),
                                  "v_next": self.v(nxt, fp), "v_goal": self.v(nxt, goal)})
        out = {"found": status == PlanStatus.FOUND, "status": status.value, "message": status.message,
               "n_steps": len(steps), "tree_size": tree.size if tree is not None else 0,
               "policy_id": getattr(self.policy, "policy_id", None), "planner": self.config.planner,
               "elapsed_ms": (time.perf_counter() - t0) * 1e3, "steps": steps, "closest": closest}
        if include_tree and tree is not None:
            out["tree"] = tree.as_dicts()
        return out


def verify_plan(result: dict, start, goal, params: HopperParams = DEFAULT_PARAMS,
                lyapunov: OrbitalLyapunov = OrbitalLyapunov(), goal_v: float = 0.1) -> dict:
    """Re-simulate the plan's controls from the start with the accurate reference path."""
    from workers.model import apex_map

    x = np.asarray(start, dtype=float)
    deviation = 0.0
    for st in result["steps"]:
        b = apex_map(x, st["control"], params, method="reference")
        if not b.ok[0]:
            return {"verified": False, "reason": f"step from {x.tolist()} failed: {b.reasons()[0]}"}
        x = b.next_states[0]
        deviation = max(deviation, float(np.abs(x - np.asarray(st["next_state"])).max()))
    v_goal = float(lyapunov.value(x, goal))
    ok = result["found"] and v_goal <= goal_v * (1 + 1e-6) and deviation < 1e-5
    return {"verified": bool(ok), "final_state": x.tolist(), "v_goal": v_goal, "max_deviation": deviation}
