from typing import Annotated

from fastapi import APIRouter, Query, Request, Response

from service.api.deps import ContextDep
from service.api.errors import file_response, responses
from service.usecases import plans
from service.usecases.fields import Id

router = APIRouter(tags=["plans"])


@router.post("/plan", response_model=plans.PlanOutcome, responses=responses(404, 413, 422, 503),
             summary="Plan a gait transition with the latest policy (Algorithm 1)")
def make_plan(req: plans.PlanRequest, ctx: ContextDep, request: Request) -> plans.PlanOutcome:
    return plans.make_plan(ctx, req, received_at=getattr(request.state, "received_at", None))


@router.get("/plans", response_model=plans.PlansPage, responses=responses(422), summary="Logged plans, newest first")
def list_plans(ctx: ContextDep, query: Annotated[plans.PlansQuery, Query()]) -> plans.PlansPage:
    return plans.list_plans(ctx, query)


@router.get("/plans/{plan_id:int}", response_model=plans.PlanOutcome, responses=responses(404, 422),
            summary="A logged plan")
def get_plan(plan_id: Id, ctx: ContextDep, include_tree: bool = False) -> plans.PlanOutcome:
    return plans.get_plan(ctx, plan_id, include_tree=include_tree)


@router.get("/plans/{plan_id:int}/figure.png", summary="The plan drawn like the paper's Fig. 6/7",
            response_class=Response, responses={**file_response("image/png"), **responses(404, 422)})
def plan_figure(plan_id: Id, ctx: ContextDep) -> Response:
    return Response(content=plans.plan_figure(ctx, plan_id), media_type="image/png")
