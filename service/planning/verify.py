"""A plan's controls re-simulated from its start with the accurate reference path."""

from __future__ import annotations

from pydantic import BaseModel

from service.planning.goal import GOAL_V
from service.planning.result import PlanResult
from workers.model import HopperParams, OrbitalLyapunov, StatePropagator, make_propagator
from workers.model.robot import PAPER, Robot, map_state

#: Largest drift of the re-simulated apex states from the planned ones that still counts as the
#: same plan: the fast path's one-step error (~3e-8) compounded over a plan's steps. In the paper's units (m/s,
#: m); another robot's drift is compared mapped onto the paper's hopper (robot.map_state), so its bound scales.
MAX_DEVIATION = 1e-5


class Verification(BaseModel):
    verified: bool
    reason: str = ""
    final_state: tuple[float, float] | None = None
    v_goal: float | None = None
    max_deviation: float | None = None
    energy_j: float | None = None  # the plan's energy re-computed on the re-simulated steps


def verify_plan(result: PlanResult, start, goal, params: HopperParams | None = None,
                lyapunov: OrbitalLyapunov | None = None, goal_v: float = GOAL_V,
                propagator: StatePropagator | None = None, *, robot: Robot = PAPER) -> Verification:
    """Verified when every step completes, the end lies in the goal region and no apex drifted
    more than MAX_DEVIATION from the plan. propagator: the model that re-simulates (default: the
    reference path of `params`, default the robot's); lyapunov: default the robot's."""
    params = robot.params if params is None else params
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    plant = propagator or make_propagator("reference", params)
    per_speed, per_length = map_state((1.0, 1.0), robot, PAPER)  # exactly (1.0, 1.0) for the paper
    x = (float(start[0]), float(start[1]))
    deviation = drift = energy = 0.0
    for st in result.steps:
        step = plant.propagate(x, st.control)
        if not step.ok:
            return Verification(verified=False, reason=f"step from {list(x)} failed: {step.status.reason}")
        nxt = step.next_state
        dx, dy = abs(nxt[0] - st.next_state[0]), abs(nxt[1] - st.next_state[1])
        deviation = max(deviation, dx, dy)
        drift = max(drift, dx * per_speed, dy * per_length)
        energy += step.energy
        x = nxt
    v_goal = lyapunov.at(x, goal)
    ok = result.found and v_goal <= goal_v * (1 + 1e-6) and drift < MAX_DEVIATION
    reason = "" if ok else ("not found" if not result.found else
                            f"final V to the goal {v_goal:.4g}" if v_goal > goal_v * (1 + 1e-6) else
                            f"drifted {deviation:.1e} from the plan")
    return Verification(verified=bool(ok), reason=reason, final_state=x, v_goal=v_goal, max_deviation=deviation,
                        energy_j=energy)
