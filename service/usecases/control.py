"""POST /control: the call a robot's apex controller makes. Given the measured apex state and the limit
cycle to steer towards, a control law's control (workers/control_laws.py: the policy's, or Eqs. 5-7 solved
online at that state), with V now, V after the step as the nominal model predicts it, and whether the
paper's decay bound holds."""

from __future__ import annotations

import threading
import time

from pydantic import BaseModel, ConfigDict, Field, field_validator

from service.usecases.context import Context
from service.usecases.fields import JsonId, OneStepLaw
from service.usecases.plan_requests import robot_state
from service.usecases.plans import valid_state
from service.usecases.robots import ROBOT_FIELD, RobotName, require_robot
from workers.model.robot import DEFAULT_ROBOT, PRESETS
from workers.online import OnlineOutcome, outcomes_described

#: What the 422 also answers (the box is the robot's: no schema of a field alone can state it).
STATE_RULE = "state or fixed_point lies outside the robot's planning box or not above its leg length"
State = robot_state("the measured apex state (xdot m/s, y m)")
FixedPoint = robot_state("the limit cycle's apex state to steer towards")


class ControlRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    robot: RobotName = ROBOT_FIELD
    state: State = Field(examples=[[3.2, 1.35]])
    fixed_point: FixedPoint = Field(examples=[[3.5, 1.3]])
    method: OneStepLaw = Field("policy", description="the control law (named as an execution's controller and a "
                               "funnels job's): policy: the trained policy's control; online: Eqs. 5-7 solved at the "
                               "state (V_k+1 <= 0.01 V_k where feasible, else the paper's bound, else the smallest "
                               "V_k+1)")
    policy_id: JsonId | None = Field(None, description="the policy (default: the robot's latest; another robot's is a "
                                                       "409); online starts from its control")

    @field_validator("state", "fixed_point")
    @classmethod
    def _valid_state(cls, v, info):
        robot = PRESETS.get(info.data.get("robot", DEFAULT_ROBOT))  # another robot's: checked by control()
        return v if robot is None else valid_state(v, robot)


class ControlAnswer(BaseModel):
    # a list, not a tuple: schemathesis 4.32's response validator fails on a top-level property's prefixItems
    control: list[float] = Field(min_length=3, max_length=3, description="[theta rad, P_c N, P_r N]")
    v_now: float = Field(description="V(state; fixed_point)")
    v_next: float | None = Field(description="V after the step under the nominal model; none when the step fails")
    decay_met: bool = Field(description="v_next <= (1 - alpha) v_now (the paper's Eq. 7)")
    method: str
    target: OnlineOutcome | None = Field(None, description=f"online: the decay met ({outcomes_described()})")
    policy_id: int | None
    elapsed_ms: float = Field(description="the time the control took, in the server")


#: An online solver per policy (by its checkpoint's sha256), its theta* hint that policy's; the theta* it finds
#: exactly are kept across requests. The last few policies asked for.
_solvers: dict = {}
_solvers_lock = threading.Lock()
MAX_SOLVERS = 4


def online_solver_for(policy, robot=None):
    from workers.control_laws import online_solver
    from workers.model.robot import PAPER

    robot = robot or PAPER
    key = (policy.sha256 or id(policy), robot)
    with _solvers_lock:
        if key not in _solvers:
            while len(_solvers) >= MAX_SOLVERS:
                _solvers.pop(next(iter(_solvers)))
            _solvers[key] = online_solver(policy, robot=robot)
        return _solvers[key]


def control(ctx: Context, req: ControlRequest) -> ControlAnswer:
    from workers.control_laws import policy_control

    t0 = time.perf_counter()
    robot_id, robot = require_robot(ctx, req.robot)
    if robot.name not in PRESETS:  # a preset's box: checked by the request model
        from service.usecases.plans import check_states

        check_states(req, robot, fields=("state", "fixed_point"))
    policy = ctx.policies.get(req.policy_id, robot_id=robot_id, robot_name=robot.name)
    u = policy_control(policy, req.fixed_point, req.state)
    if req.method == "online":
        out = online_solver_for(policy, robot).solve(req.state, req.fixed_point, warm=u)
        return ControlAnswer(control=list(out.control), v_now=out.v_now, v_next=out.v_next, decay_met=out.decay_met,
                             method="online", target=out.target, policy_id=policy.policy_id,
                             elapsed_ms=(time.perf_counter() - t0) * 1000.0)
    from workers.online import predict

    v_now, v_next, met = predict(req.state, req.fixed_point, u, robot.lyapunov(), robot.params)
    return ControlAnswer(control=list(u), v_now=v_now, v_next=v_next, decay_met=met, method="policy",
                         policy_id=policy.policy_id, elapsed_ms=(time.perf_counter() - t0) * 1000.0)


__all__ = ["ControlAnswer", "ControlRequest", "control"]
