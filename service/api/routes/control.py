from fastapi import APIRouter, Request

from service.api.deps import ContextDep, in_turn
from service.api.errors import responses
from service.api.rate_limits import rate_limited
from service.usecases import control as control_usecase
from service.usecases.gate import Turn

router = APIRouter(tags=["control"])


@router.post("/control", response_model=control_usecase.ControlAnswer,
             responses=responses(404, 409, 413, 422, 429, 503, rules=control_usecase.STATE_RULE),
             dependencies=[rate_limited("control")],
             summary="The control at a measured apex state towards a limit cycle: the policy's, or solved online")
async def control(req: control_usecase.ControlRequest, ctx: ContextDep, request: Request) -> control_usecase.ControlAnswer:
    return await in_turn(request, Turn.control(lambda: control_usecase.control(ctx, req)))  # before anonymous load
