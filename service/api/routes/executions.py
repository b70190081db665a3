import threading
from typing import Annotated

from fastapi import APIRouter, Query, Request, Response
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse

from service.api.deps import ContextDep, in_turn
from service.api.errors import file_response, responses
from service.api.rate_limits import computing_write_route, rate_limited
from service.usecases import executions
from service.usecases.fields import Id
from service.usecases.gate import Turn
from service.usecases.job_views import JobView

router = APIRouter(tags=["executions"])


@router.post("/plans/{plan_id:id}/executions", status_code=201, response_model=executions.ExecutionView,
             responses={202: {"model": JobView, "description": "A long execution (more than HOPPER_SYNC_EXECUTION_"
                              "STEPS simulated steps, or still running after HOPPER_SYNC_EXECUTION_SECONDS), "
                              "queued as an `execute` job: poll GET /jobs/{id} (the Location header); its result "
                              "names the execution"}, **responses(404, 409, 422)},
             **computing_write_route("execution"),
             summary="Execute a stored plan on a plant: seeded trials against pushes and model error")
async def execute_plan(plan_id: Id, req: executions.ExecutionRequest, ctx: ContextDep, request: Request):
    stop = threading.Event()  # set when the client disconnects: the trials stop, the slot is freed
    out = await in_turn(request, lambda: executions.request_execution(ctx, plan_id, req, stop=stop), stop=stop)
    if isinstance(out, JobView):
        return JSONResponse(status_code=202, content=jsonable_encoder(out), headers={"Location": f"/jobs/{out.id}"})
    return out


@router.get("/executions", response_model=executions.ExecutionsPage, responses=responses(404, 422),
            summary="Executions, newest first (without their trials)")
def list_executions(ctx: ContextDep, query: Annotated[executions.ExecutionsQuery, Query()]) -> executions.ExecutionsPage:
    return executions.list_executions(ctx, query)


@router.get("/executions/{execution_id:id}", response_model=executions.ExecutionView, responses=responses(404, 422),
            summary="An execution: its parameters, summary and every trial")
def get_execution(execution_id: Id, ctx: ContextDep, include_trials: bool = True) -> executions.ExecutionView:
    return executions.get_execution(ctx, execution_id, include_trials=include_trials)


@router.get("/executions/{execution_id:id}/figure.png", response_class=Response, dependencies=[rate_limited("figure")],
            responses={**file_response("image/png"), **responses(404, 409, 422)},
            summary="V per step against the funnel bound, and the trials' apex states over the plan")
async def execution_figure(execution_id: Id, ctx: ContextDep, request: Request) -> Response:
    png = await in_turn(request, Turn.figure(lambda: executions.execution_figure(ctx, execution_id)))
    return Response(content=png, media_type="image/png")


@router.get("/executions/{execution_id:id}/animation.gif", response_class=Response,
            dependencies=[rate_limited("figure")],
            responses={**file_response("image/gif"), **responses(404, 409, 422)},
            summary="The hopper (body, leg, foot) through one trial (on a terrain plan's execution: over its terrain, "
                    "a trip or a miss crossed where it happened)")
async def execution_animation(execution_id: Id, ctx: ContextDep, request: Request,
                              trial: Annotated[int, Query(ge=0, le=999)] = 0) -> Response:
    gif = await in_turn(request, Turn.figure(lambda: executions.execution_animation(ctx, execution_id, trial)))
    return Response(content=gif, media_type="image/gif")
