import threading
from typing import Annotated

from fastapi import APIRouter, Query, Request, Response

from service.api.deps import ContextDep, in_turn
from service.api.errors import file_response, responses
from service.api.access import Anonymous, is_stranger
from service.api.rate_limits import PlanRateLimited, rate_limited
from service.usecases import plans
from service.usecases.fields import Id
from service.usecases.gate import Turn

router = APIRouter(tags=["plans"])


@router.post("/plan", response_model=plans.PlanOutcome,
             responses=responses(404, 409, 413, 422, 429, 503, rules=plans.STATE_RULE),
             dependencies=[PlanRateLimited], summary="Plan a gait transition with the latest policy (Algorithm 1)")
async def make_plan(body: plans.PlanRequest, ctx: ContextDep, request: Request,
                    anonymous: Anonymous) -> plans.PlanOutcome:
    received_at = getattr(request.state, "received_at", None)
    stop = threading.Event()  # set when the client disconnects: planning ends as if its budget were spent
    turn = plans.planning(ctx, body, received_at=received_at, anonymous=anonymous, stranger=is_stranger(request),
                          stop=stop)
    return await in_turn(request, turn, stop=stop)


@router.get("/plans", response_model=plans.PlansPage, responses=responses(404, 422), summary="Logged plans, newest first")
def list_plans(ctx: ContextDep, query: Annotated[plans.PlansQuery, Query()]) -> plans.PlansPage:
    return plans.list_plans(ctx, query)


@router.get("/plans/{plan_id:id}", response_model=plans.PlanOutcome, responses=responses(404, 422),
            summary="A logged plan")
def get_plan(plan_id: Id, ctx: ContextDep, include_tree: bool = False) -> plans.PlanOutcome:
    return plans.get_plan(ctx, plan_id, include_tree=include_tree)


@router.get("/plans/{plan_id:id}/figure.png", summary="The plan drawn like the paper's Fig. 6/7",
            dependencies=[rate_limited("figure")],
            response_class=Response, responses={**file_response("image/png"), **responses(404, 422)})
async def plan_figure(plan_id: Id, ctx: ContextDep, request: Request) -> Response:
    png = await in_turn(request, Turn.figure(lambda: plans.plan_figure(ctx, plan_id)))
    return Response(content=png, media_type="image/png")
