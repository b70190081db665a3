"""A terrain plan's controls re-simulated from its start on the reference path's TerrainPropagator."""

from __future__ import annotations

from service.planning.goal import GOAL_V
from service.planning.space import StateValidity
from service.planning.verify import MAX_DEVIATION, Verification
from workers.model import make_propagator
from workers.model.robot import PAPER, Robot
from workers.model.terrain import Terrain
from workers.model.terrain_step import TerrainPropagator

#: The start of a reason that a step left the planning box (the use case's advice quotes it).
OUTSIDE_BOX = "outside the valid states"


def _grown(robot: Robot, tol: float) -> StateValidity:
    """The robot's valid states grown by tol on every side: the reference path may drift that far from a plan
    the fast path kept on the box's edge."""
    v = StateValidity.for_robot(robot)
    return StateValidity(v.box.shrunk(-tol, -tol), v.min_height - tol)


def outside_box(k: int, stance, node, robot: Robot, tol: float = MAX_DEVIATION) -> str:
    """Why step k (1-based) left the robot's valid states (grown by tol): the stance it starts from (xdot, Y - h
    over its foothold) or the apex it reaches (relative to that foothold); "" when neither did."""
    valid = _grown(robot, tol)
    for what, x in (("the stance it starts from, relative to its foothold", stance),
                    ("the apex it reaches, relative to its foothold", node)):
        if not valid(x):
            return (f"step {k} {OUTSIDE_BOX}: {what}: {StateValidity.for_robot(robot).explain(x)}; the policy and "
                    "the funnels are used outside their domain")
    return ""


def box_advice(verification: Verification | None) -> str | None:
    """The answer's advice for a plan whose re-simulation left the valid states (outside_box's reason), else None."""
    if verification is None or verification.verified or OUTSIDE_BOX not in verification.reason:
        return None
    return f"{verification.reason}: its funnels do not hold there, so do not execute it"


def verify_terrain_plan(result, start, goal, terrain: Terrain, *, goal_x: float | None = None, robot: Robot = PAPER,
                        goal_v: float = GOAL_V, propagator: TerrainPropagator | None = None) -> Verification:
    """Verified when every step touches down and completes on the reference path, starts its stance and reaches
    its apex (both relative to its foothold) within the robot's valid states, lands within MAX_DEVIATION of the
    plan (the foothold and the next apex), and the end is the goal gait (relative to its last foothold) beyond
    goal_x."""
    plant = propagator or TerrainPropagator(make_propagator("reference", robot.params), terrain)
    lyapunov = robot.lyapunov()
    x = tuple(float(v) for v in start)
    rel = (x[1], x[2] - float(terrain.height_at(x[0])))
    deviation = energy = 0.0
    for k, st in enumerate(result.steps, 1):
        out = plant.propagate(x, st.control)
        if not out.ok:
            return Verification(verified=False, reason=f"step from {list(x)} failed: {out.reason}")
        why = outside_box(k, (x[1], out.descent.relative_y), out.step.next_state, robot)
        if why:
            return Verification(verified=False, reason=why, final_state=out.step.next_state)
        dev = max([abs(a - b) for a, b in zip(out.next_state, st.next_state)] +
                  [abs(a - b) for a, b in zip(out.foothold, st.foothold)])
        deviation = max(deviation, dev)
        energy += out.energy
        x, rel = out.next_state, out.step.next_state
    v_goal = lyapunov.at(rel, goal)
    beyond = goal_x is None or x[0] >= goal_x
    ok = result.found and beyond and v_goal <= goal_v * (1 + 1e-6) and deviation < MAX_DEVIATION
    reason = "" if ok else ("not found" if not result.found else f"ends at X = {x[0]:.4g} < goal_x" if not beyond else
                            f"final V to the goal {v_goal:.4g}" if v_goal > goal_v * (1 + 1e-6) else
                            f"drifted {deviation:.1e} from the plan")
    return Verification(verified=bool(ok), reason=reason, final_state=rel, v_goal=v_goal, max_deviation=deviation,
                        energy_j=energy)
