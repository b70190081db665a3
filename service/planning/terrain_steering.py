"""SELECT_INPUT and SIMULATION on a terrain (issue 32): the steps a terrain planner tries from a node, and why a
start no step leaves is stuck (terrain_space.py says what a node and its validity are).

- SELECT_INPUT (select_on_terrain): the policy's control at the relative state the stance will see,
  (xdot, Y - h_next). h_next depends on the control (the foot angle), so it is found by iteration: the control
  for the last foothold's height, its descent's foothold, the control for that, ... until the foothold stays
  (FOOTHOLD_TRIES at most). On a level run the first guess stands: the flat control.
- Where the ground fails that control (its descent trips, misses a gap or runs off the end, or its foothold
  leaves the stance outside the valid states) and the caller allows it (a terrain planner once its tree has
  stalled: TerrainPlanning.stalled), the steering falls back on the footholds (terrain_steps): that
  control with its angle moved into each interval of admissible touchdown angles (workers/footholds.py: on
  ground, MARGIN_L0 leg lengths from every edge), its forces kept, the nearest angle first (FOOTHOLD_FALLBACKS
  of them). The policy alone never changes its angle enough to clear a gap just ahead (a new user's trial: a
  0.6 m gap 0.55 m ahead was never crossed). A step the ground did not fail is never replaced, so on flat
  ground every step is the policy's.
- A start is stuck (blocked_start, checked before planning) when no touchdown angle reaches ground, or every
  foothold leaves the stance outside the valid states: the plan answers no_path at once, with the reason. A
  tree that never left its start otherwise is explained by stepping random controls from it (probe_start).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from service.planning.terrain_space import TerrainTask
from workers.footholds import IV_HEIGHT, IV_HI, IV_LO
from workers.model.descent import descend
from workers.model.terrain_step import TerrainStepOutcome

#: The foothold-finding iterations of SELECT_INPUT (the control, its foothold, the control for it, ...).
FOOTHOLD_TRIES = 3
#: The admissible intervals the steering tries when the ground fails the policy's control.
FOOTHOLD_FALLBACKS = 3
#: Random controls probe_start draws from a start no step left.
PROBE_CONTROLS = 2000


def select_on_terrain(controls, task: TerrainTask, x_fixed, apex, y_rel: float, h_ref: float):
    """SELECT_INPUT on a terrain: the control sampler's control towards x_fixed at the relative state the
    stance will see, (xdot, Y - h_next), h_next found by iterating control and foothold (FOOTHOLD_TRIES)."""
    return control_over_foothold(lambda y: controls.select(x_fixed, (apex[1], y)), task.terrain,
                                 task.propagator.params, apex, h_ref, y_rel)


def control_over_foothold(choose, terrain, params, apex, h: float, y: float):
    """choose(y)'s control at the apex height y = Y - h_next over the foothold that control's descent lands on:
    the control for the last foothold's height h (y its Y - h), its descent's foothold, the control for that,
    ... until the foothold stays (FOOTHOLD_TRIES at most). On a level run the first guess stands. SELECT_INPUT
    of a terrain plan, and a flat law following one (Controller.control_over_foothold)."""
    Y = apex[2]
    u = choose(y)
    for _ in range(FOOTHOLD_TRIES - 1):
        d = descend(terrain, apex, float(u[0]), params)
        if not d.ok or d.height == h:
            break
        h = d.height
        u = choose(Y - h)
    return u


@dataclass(frozen=True)
class TerrainEdge:
    """One step from a node: its control, the terrain step and the child's tree state, apex and foothold."""

    control: tuple[float, float, float]
    outcome: TerrainStepOutcome
    state: tuple[float, float, float]  # (xdot', y_rel', X')
    apex: tuple[float, float, float]  # (X', xdot', Y')
    foothold: tuple[float, float]
    stance: tuple[float, float]  # (xdot, Y - h): the parent's apex over the foothold, where the flat step started

    @property
    def relative(self) -> tuple[float, float]:
        return (self.state[0], self.state[1])


def terrain_step(si, task: TerrainTask, tree, node: int, x_fixed, control=None, *,
                 fallback: bool = True) -> TerrainEdge | None:
    """SIMULATION on a terrain from `node` towards x_fixed: the first of terrain_steps' edges (None when none)."""
    return next(terrain_steps(si, task, tree, node, x_fixed, control, fallback=fallback), None)


def terrain_steps(si, task: TerrainTask, tree, node: int, x_fixed, control=None, *, fallback: bool = True):
    """The steps from `node` towards x_fixed, in the order to try them: SELECT_INPUT's control (or `control`),
    then, when the ground failed it (its descent did not touch down, or its stance is not valid), the fallback on
    the footholds (the module's doc). A step is yielded only if it completed and its stance started inside the
    valid states (si.validity: the box, above l0, without the planner's margin); the child's validity is the
    caller's (the node's or the goal's)."""
    apex = tree.apex(node)
    u = control if control is not None else select_on_terrain(si.controls, task, x_fixed, apex,
                                                              float(tree.states[node, 1]), tree.h_ref[node])
    e, ground = _edge(si, task, apex, u)
    if e is not None:
        yield e
    if not (ground and fallback) or control is not None or task.footholds is None:
        return
    theta = float(u[0])
    ivs = task.footholds.intervals(apex)
    # the control's own forces, its angle moved into each interval: no other SELECT_INPUT (the online law's is a
    # solve of its own, some 10-100 ms: one per interval made a bench's terrain plans 2.5 times as long)
    angles = sorted((min(max(theta, float(lo)), float(hi)) for lo, hi in zip(ivs[:, IV_LO], ivs[:, IV_HI])),
                    key=lambda th: abs(th - theta))
    for th in angles[:FOOTHOLD_FALLBACKS]:
        e, _ = _edge(si, task, apex, (th, float(u[1]), float(u[2])))
        if e is not None:
            yield e


def _edge(si, task: TerrainTask, apex, u) -> tuple[TerrainEdge | None, bool]:
    """The step from apex with control u (None unless it completed with its stance valid), and whether the ground
    failed it: its descent did not touch down, or its foothold left the stance outside the valid states (never
    on flat ground, where the stance is the node's own valid state)."""
    u = (float(u[0]), float(u[1]), float(u[2]))
    out = task.propagator.propagate(apex, u)
    if not out.ok:
        return None, not out.descent.ok
    stance = (apex[1], float(out.descent.relative_y))  # the flat step's start: the policy's and the funnel's domain
    if not si.validity(stance):
        return None, True
    X1, xdot1, Y1 = out.next_state
    rel = out.step.next_state  # the flat model's (xdot', y') on the foothold: exactly, not Y' - h recomputed
    return TerrainEdge(u, out, (float(rel[0]), float(rel[1]), float(X1)), (X1, xdot1, Y1), out.foothold, stance), False


def blocked_start(si, task: TerrainTask, start) -> str | None:
    """Why no step can leave the start (X, xdot, Y), when the terrain is the reason: no touchdown angle puts the
    toe on ground (no margin asked: any touchdown), or every foothold leaves the stance outside the valid
    states. Both to the footholds' grid (a touchdown window narrower than its 0.01 rad may be missed). None when
    some foothold's stance is valid (the steps, not the ground, may fail there) or the task has no footholds."""
    if task.footholds is None:
        return None
    X, xdot, Y = (float(v) for v in start)
    anywhere = replace(task.footholds, margin=0.0)
    ivs = anywhere.intervals((X, xdot, Y))
    lo, hi = anywhere.theta
    if not len(ivs):
        return (f"no touchdown angle in [{lo:g}, {hi:g}] rad from the start puts the toe on ground: each trips, "
                "misses a gap or runs off the end; start farther from the obstacle, or at another speed or apex "
                "height")
    heights = sorted({float(h) for h in ivs[:, IV_HEIGHT]})
    if any(si.validity((xdot, Y - h)) for h in heights):
        return None
    why = "; ".join(f"on ground at h = {h:g} m: {si.validity.explain((xdot, Y - h))}" for h in heights)
    return (f"every foothold the start can reach leaves its stance outside the valid states ({why}): no step can "
            "leave the start; start higher, or from where the ground ahead is within reach")


def probe_start(si, task: TerrainTask, start, force_max: tuple[float, float], n: int = PROBE_CONTROLS,
                seed: int = 0) -> str:
    """Why a plan's tree never left its start, found by stepping n random controls from it (probe's counts):
    none making a node, the start is a dead end for any control; some, the policy's steps failed, not the start."""
    head, nodes = probe(si, task, start, force_max, n, seed, where="the start")
    if nodes == 0:
        return (head + ": none makes a node, so this start is most likely a dead end (a count, not a proof: a "
                "window narrower than the samples' spacing is missed); start elsewhere on the ground")
    return (head + f", and {nodes} would make a node: none of the policy's controls did (its table may not reach "
            "this state); plan from a start nearer the states its table holds")


def probe(si, task: TerrainTask, apex, force_max: tuple[float, float], n: int = PROBE_CONTROLS, seed: int = 0, *,
          where: str) -> tuple[str, int]:
    """n random controls stepped from the apex (X, xdot, Y) with the planner's own rules (theta over the
    footholds' bounds, the forces over [0, force_max]): a sentence of how many the ground failed (a trip, a miss,
    a stance outside the valid states), how many landed outside the valid states or the planner's margin, and
    the number that would have made a node."""
    rng = np.random.default_rng(seed)
    lo, hi = task.footholds.theta if task.footholds is not None else (-0.5, 1.0)
    u = np.c_[rng.uniform(lo, hi, n), rng.uniform(0, force_max[0], n), rng.uniform(0, force_max[1], n)]
    b = task.propagator.batch(np.tile(np.asarray(apex, float), (n, 1)), u)
    landed = b.descent.ok
    stance_ok = np.array([bool(landed[i]) and si.validity((float(apex[1]), float(b.descent.relative_y[i])))
                          for i in range(n)])
    done = b.ok & stance_ok
    child = [tuple(b.step.next_states[i]) for i in np.flatnonzero(done)]
    valid = sum(bool(si.validity(c)) for c in child)
    nodes = sum(bool(si.node_validity(c)) for c in child)
    parts = [f"{int((~landed).sum())} do not touch down (trip, miss, off the end)",
             f"{int((landed & ~stance_ok).sum())} leave the stance outside the valid states",
             f"{int((landed & stance_ok & ~b.ok).sum())} fail in stance or flight",
             f"{len(child) - valid} land outside the valid states"]
    if valid > nodes:
        parts.append(f"{valid - nodes} land within the planner's margin")
    return f"of {n:,} random controls from {where}, " + ", ".join(parts), nodes
