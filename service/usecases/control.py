"""POST /control: the call a robot's apex controller makes. Given the measured apex state and the limit
cycle to steer towards, the control from the policy or solved online (Eqs. 5-7 at that state), with V
now, V after the step as the nominal model predicts it, and whether the paper's decay bound holds."""

from __future__ import annotations

import threading
import time
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from service.usecases.context import Context
from service.usecases.fields import JsonId
from service.usecases.plans import apex_state, valid_state

State = apex_state("the measured apex state (xdot m/s, y m)")
FixedPoint = apex_state("the limit cycle's apex state to steer towards")


class ControlRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    state: State = Field(examples=[[3.2, 1.35]])
    fixed_point: FixedPoint = Field(examples=[[3.5, 1.3]])
    method: Literal["policy", "online"] = Field("policy", description="policy: the trained policy's control; "
                                                "online: Eqs. 5-7 solved at the state (V_k+1 <= 0.01 V_k where "
                                                "feasible, else the paper's bound, else the smallest V_k+1)")
    policy_id: JsonId | None = Field(None, description="the policy (default: the latest); online starts from its control")

    @field_validator("state", "fixed_point")
    @classmethod
    def _valid_state(cls, v):
        return valid_state(v)


class ControlAnswer(BaseModel):
    # a list, not a tuple: schemathesis 4.32's response validator fails on a top-level property's prefixItems
    control: list[float] = Field(min_length=3, max_length=3, description="[theta rad, P_c N, P_r N]")
    v_now: float = Field(description="V(state; fixed_point)")
    v_next: float | None = Field(description="V after the step under the nominal model; none when the step fails")
    decay_met: bool = Field(description="v_next <= (1 - alpha) v_now (the paper's Eq. 7)")
    method: str
    target: str | None = Field(None, description="online: the decay met: tight, paper, fallback or fixed point")
    policy_id: int | None
    elapsed_ms: float = Field(description="the time the control took, in the server")


_solver = threading.local()  # an OnlineSolver per worker thread: its theta* cache is not shared across threads


def control(ctx: Context, req: ControlRequest) -> ControlAnswer:
    t0 = time.perf_counter()
    policy = ctx.policies.get(req.policy_id)
    from service.planning.sampling import PolicyControlSampler

    controls = PolicyControlSampler(policy)
    u = controls.select(req.fixed_point, req.state)
    if req.method == "online":
        from workers.online import OnlineSolver

        if getattr(_solver, "online", None) is None:
            _solver.online = OnlineSolver()
        _solver.online.theta_hint = lambda fp: controls.select(fp, fp)[0]  # this request's policy
        out = _solver.online.solve(req.state, req.fixed_point, warm=u)
        return ControlAnswer(control=list(out.control), v_now=out.v_now, v_next=out.v_next, decay_met=out.decay_met,
                             method="online", target=out.target, policy_id=policy.policy_id,
                             elapsed_ms=(time.perf_counter() - t0) * 1000.0)
    from workers.online import predict

    v_now, v_next, met = predict(req.state, req.fixed_point, u)
    return ControlAnswer(control=list(u), v_now=v_now, v_next=v_next, decay_met=met, method="policy",
                         policy_id=policy.policy_id, elapsed_ms=(time.perf_counter() - t0) * 1000.0)


__all__ = ["ControlAnswer", "ControlRequest", "control"]
