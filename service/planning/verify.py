"""A plan's controls re-simulated from its start with the accurate reference path."""

from __future__ import annotations

from pydantic import BaseModel

from service.planning.goal import GOAL_V
from service.planning.result import PlanResult
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov, StatePropagator, make_propagator

#: Largest drift of the re-simulated apex states from the planned ones that still counts as the
#: same plan: the fast path's one-step error (~3e-8) compounded over a plan's steps.
MAX_DEVIATION = 1e-5


class Verification(BaseModel):
    verified: bool
    reason: str = ""
    final_state: tuple[float, float] | None = None
    v_goal: float | None = None
    max_deviation: float | None = None
    energy_j: float | None = None  # the plan's energy re-computed on the re-simulated steps


def verify_plan(result: PlanResult, start, goal, params: HopperParams = DEFAULT_PARAMS,
                lyapunov: OrbitalLyapunov = OrbitalLyapunov(), goal_v: float = GOAL_V,
                propagator: StatePropagator | None = None) -> Verification:
    """Verified when every step completes, the end lies in the goal region and no apex drifted
    more than MAX_DEVIATION from the plan. propagator: the model that re-simulates (default: the
    reference path of `params`)."""
    plant = propagator or make_propagator("reference", params)
    x = (float(start[0]), float(start[1]))
    deviation = energy = 0.0
    for st in result.steps:
        step = plant.propagate(x, st.control)
        if not step.ok:
            return Verification(verified=False, reason=f"step from {list(x)} failed: {step.status.reason}")
        nxt = step.next_state
        deviation = max(deviation, abs(nxt[0] - st.next_state[0]), abs(nxt[1] - st.next_state[1]))
        energy += step.energy
        x = nxt
    v_goal = lyapunov.at(x, goal)
    ok = result.found and v_goal <= goal_v * (1 + 1e-6) and deviation < MAX_DEVIATION
    reason = "" if ok else ("not found" if not result.found else
                            f"final V to the goal {v_goal:.4g}" if v_goal > goal_v * (1 + 1e-6) else
                            f"drifted {deviation:.1e} from the plan")
    return Verification(verified=bool(ok), reason=reason, final_state=x, v_goal=v_goal, max_deviation=deviation,
                        energy_j=energy)
