from fastapi import APIRouter, Path

from service.api.access import WRITE_ROUTE
from service.api.deps import ContextDep
from service.api.errors import responses
from service.usecases import robots

router = APIRouter(prefix="/robots", tags=["robots"])
Name = robots.RobotName


@router.get("", response_model=list[robots.RobotView], summary="The stored robots (the paper's hopper is `paper`)")
def list_robots(ctx: ContextDep) -> list[robots.RobotView]:
    return robots.list_robots(ctx)


@router.post("", status_code=201, response_model=robots.RobotView, responses=responses(404, 409, 422),
             **WRITE_ROUTE,
             summary="Add a robot: its fields, a preset ({\"preset\": \"small\"}) or a dynamically similar image of "
                     "a stored one; robots are never changed, a new one is added")
def add_robot(req: robots.RobotRequest, ctx: ContextDep) -> robots.RobotView:
    return robots.add_robot(ctx, req)


@router.get("/{name}", response_model=robots.RobotView, responses=responses(404, 422),
            summary="One robot, and the rows per table that belong to it")
def show_robot(name: Name, ctx: ContextDep) -> robots.RobotView:
    return robots.show_robot(ctx, name)


@router.delete("/{name}", response_model=robots.RobotDeleted, responses=responses(404, 409, 422), **WRITE_ROUTE,
               summary="Delete a robot no row uses (409 with what uses it; the paper's hopper is never deleted)")
def delete_robot(name: Name, ctx: ContextDep) -> robots.RobotDeleted:
    return robots.delete_robot(ctx, name)
