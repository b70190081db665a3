"""The model on its own: one step per row, limit cycles, and the policy's controls."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel

from service.usecases.context import Context
from service.usecases.errors import InvalidRequest, WorkFailed
from service.usecases.robots import require_robot
from workers.model.robot import PAPER, Robot


class LimitCycleView(BaseModel):
    xdot: float
    y: float
    theta_star: float
    mcot: float
    one_step_error: float


class PaperLimitCycle(LimitCycleView):
    paper_theta_star: float
    difference: float


def simulate(states: np.ndarray, controls: np.ndarray, *, reference: bool = False, robot: Robot = PAPER):
    """One apex-to-apex step per row of `robot` (a workers.model.StepBatch; failed rows carry their reason); the fast
    path at the robot's own step."""
    from workers.model import apex_map

    units = {} if robot == PAPER or reference else {"dt": robot.dt}
    try:
        return apex_map(states, controls, robot.params, method="reference" if reference else "fast", **units)
    except ValueError as exc:
        raise InvalidRequest(str(exc)) from None


def limit_cycle(xdot: float, y: float, robot: Robot = PAPER) -> LimitCycleView:
    """The limit cycle of `robot` through (xdot, y): theta* with no actuation."""
    from workers.model import NoLimitCycleError, find_limit_cycle

    try:
        lc = find_limit_cycle(xdot, y, robot.params)
    except NoLimitCycleError as exc:
        raise WorkFailed(str(exc)) from None
    except ValueError as exc:
        raise InvalidRequest(str(exc)) from None
    return LimitCycleView(xdot=lc.xdot, y=lc.y, theta_star=lc.theta, mcot=lc.mcot, one_step_error=lc.error)


def paper_limit_cycles() -> list[PaperLimitCycle]:
    """The paper's 7 limit cycles, ours beside theirs."""
    from workers.reference_data.compare import compare_limit_cycles

    return [PaperLimitCycle(**r) for r in compare_limit_cycles()]


def predict(ctx: Context, fixed_points: np.ndarray, states: np.ndarray, *, policy: int | str | None = "latest",
            robot: str | None = None):
    """The policy's controls (N, 3) for fixed points x_i and states x_k (N, 2 each); and its id. The latest policy
    of `robot` (the paper's by default); a policy of another robot than a named one is a Conflict."""
    robot_id, chosen = require_robot(ctx, robot)
    pol = ctx.policies.get(policy, robot_id=robot_id, robot_name=chosen.name)
    return pol(fixed_points, states), pol.policy_id
