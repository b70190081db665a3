from typing import Annotated

from fastapi import APIRouter, Query

from service.api.access import WRITE_ROUTE
from service.api.deps import ContextDep
from service.api.errors import responses
from service.usecases import terrains
from service.usecases.fields import Id, PageQuery

router = APIRouter(prefix="/terrains", tags=["terrains"])


@router.get("", response_model=terrains.TerrainsPage, responses=responses(422),
            summary="Stored terrains (flat, the presets used so far, those sent with plans or added)")
def list_terrains(ctx: ContextDep, query: Annotated[PageQuery, Query()]) -> terrains.TerrainsPage:
    return terrains.list_terrains(ctx, query)


@router.get("/{terrain_id:id}", response_model=terrains.TerrainView, responses=responses(404, 422),
            summary="One terrain: its segments and the plans and executions that ran on it")
def get_terrain(terrain_id: Id, ctx: ContextDep) -> terrains.TerrainView:
    return terrains.show_terrain(ctx, terrain_id)


@router.post("", status_code=201, response_model=terrains.TerrainView,
             responses=responses(409, 413, 422, 503, rules=terrains.RULE),
             **WRITE_ROUTE, summary="Store a terrain: its segments or a generated course, named or not")
def add_terrain(req: terrains.TerrainRequest, ctx: ContextDep) -> terrains.TerrainView:
    return terrains.add_terrain(ctx, req)
