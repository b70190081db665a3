"""The model on its own: one step per row, limit cycles, and the policy's controls."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel

from service.usecases.context import Context
from service.usecases.errors import InvalidRequest, WorkFailed


class LimitCycleView(BaseModel):
    xdot: float
    y: float
    theta_star: float
    mcot: float
    one_step_error: float


class PaperLimitCycle(LimitCycleView):
    paper_theta_star: float
    difference: float


def simulate(states: np.ndarray, controls: np.ndarray, *, reference: bool = False):
    """One apex-to-apex step per row (a workers.model.StepBatch; failed rows carry their reason)."""
    from workers.model import apex_map

    try:
        return apex_map(states, controls, method="reference" if reference else "fast")
    except ValueError as exc:
        raise InvalidRequest(str(exc)) from None


def limit_cycle(xdot: float, y: float) -> LimitCycleView:
    from workers.model import NoLimitCycleError, find_limit_cycle

    try:
        lc = find_limit_cycle(xdot, y)
    except NoLimitCycleError as exc:
        raise WorkFailed(str(exc)) from None
    except ValueError as exc:
        raise InvalidRequest(str(exc)) from None
    return LimitCycleView(xdot=lc.xdot, y=lc.y, theta_star=lc.theta, mcot=lc.mcot, one_step_error=lc.error)


def paper_limit_cycles() -> list[PaperLimitCycle]:
    """The paper's 7 limit cycles, ours beside theirs."""
    from workers.reference_data.compare import compare_limit_cycles

    return [PaperLimitCycle(**r) for r in compare_limit_cycles()]


def predict(ctx: Context, fixed_points: np.ndarray, states: np.ndarray, *, policy: int | str | None = "latest"):
    """The policy's controls (N, 3) for fixed points x_i and states x_k (N, 2 each); and its id."""
    pol = ctx.policies.get(policy)
    return pol(fixed_points, states), pol.policy_id
