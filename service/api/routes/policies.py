from typing import Annotated

from fastapi import APIRouter, Query, Request, Response

from service.api.deps import ContextDep, in_turn
from service.api.errors import file_response, responses
from service.api.rate_limits import rate_limited
from service.usecases.fields import Id
from service.usecases import funnels, inspection
from service.usecases.robots import RobotName
from service.usecases.gate import Turn

router = APIRouter(prefix="/policies", tags=["policies"])
Law = Annotated[funnels.FunnelController, Query(description=funnels.CONTROLLER_DESCRIPTION)]


@router.get("", response_model=inspection.PoliciesPage, responses=responses(404, 422),
            summary="Trained policies, newest first")
def list_policies(ctx: ContextDep, query: Annotated[inspection.PoliciesQuery, Query()]) -> inspection.PoliciesPage:
    return inspection.list_policies(ctx, query)


@router.get("/{policy_id:id}", response_model=inspection.PolicyView, summary="One trained policy",
            responses=responses(404, 422))
def get_policy(policy_id: Id, ctx: ContextDep) -> inspection.PolicyView:
    return inspection.policy(ctx, policy_id)


@router.get("/latest", response_model=inspection.PolicyView, summary="The policy the planner uses now (for a robot)",
            responses=responses(404, 422))
def latest_policy(ctx: ContextDep, robot: Annotated[RobotName | None, Query(
        description="the robot whose latest policy (its plans use it; default: the newest of all)")] = None
                  ) -> inspection.PolicyView:
    return inspection.latest_policy(ctx, robot)


@router.get("/{policy_id:id}/funnels", response_model=funnels.FunnelsReport, responses=responses(404, 422),
            summary="The policy's verified funnels: c* per fixed point (POST /jobs/funnels computes them)")
def policy_funnels(policy_id: Id, ctx: ContextDep, controller: Law = "policy") -> funnels.FunnelsReport:
    return funnels.policy_funnels(ctx, policy_id, controller)


@router.get("/{policy_id:id}/funnels.png", summary="Each fixed point's ellipse with its verified level inside it",
            response_class=Response, responses={**file_response("image/png"), **responses(404, 422)},
            dependencies=[rate_limited("figure")])
async def funnels_figure(policy_id: Id, ctx: ContextDep, request: Request,
                         controller: Law = "policy") -> Response:
    png = await in_turn(request, Turn.figure(lambda: funnels.funnels_figure(ctx, policy_id, controller)))
    return Response(content=png, media_type="image/png")
