from typing import Annotated

from fastapi import APIRouter, Path, Query

from service.api.access import WRITE_ROUTE
from service.api.deps import ContextDep
from service.api.errors import responses
from service.usecases import terrain_presets, terrains
from service.usecases.fields import Id, PageQuery

router = APIRouter(prefix="/terrains", tags=["terrains"])

#: A name in the path: a name's characters in either case, not digits only (1-10 digits are an id: the route
#: above). One no terrain can have (say "None", upper case: what a link from an unnamed terrain's null name
#: gives) is simply not found (404 naming it), as a well-formed name nobody stored is; the name rule itself is
#: checked where a name is given to a terrain (POST /terrains).
PathName = Annotated[str, Path(min_length=1, max_length=60, pattern=r"^[A-Za-z0-9_-]*[A-Za-z_-][A-Za-z0-9_-]*$",
                               description="a stored terrain's name")]


@router.get("", response_model=terrains.TerrainsPage, responses=responses(422),
            summary="Stored terrains (flat, the presets used so far, those sent with plans or added)")
def list_terrains(ctx: ContextDep, query: Annotated[PageQuery, Query()]) -> terrains.TerrainsPage:
    return terrains.list_terrains(ctx, query)


@router.get("/{terrain_id:id}", response_model=terrains.TerrainView, responses=responses(404, 422),
            summary="One terrain: its segments and the plans and executions that ran on it")
def get_terrain(terrain_id: Id, ctx: ContextDep) -> terrains.TerrainView:
    return terrains.show_terrain(ctx, terrain_id)


# "presets" is the one name a stored terrain cannot take (POST /terrains refuses it, 422): the names' routes below
# match every other (their convertor), so this path answers GET alone
@router.get("/presets", response_model=list[terrain_presets.PresetView], responses=responses(),
            summary="The presets: each one's kind, parameters, description and ground (plan on one by its name)")
def list_terrain_presets() -> list[terrain_presets.PresetView]:
    return terrain_presets.list_presets()


@router.get("/{name:terrain_name}", response_model=terrains.TerrainView, responses=responses(404, 422),
            summary="One terrain by its name (a preset's once a plan used it)")
def get_terrain_by_name(name: PathName, ctx: ContextDep) -> terrains.TerrainView:
    return terrains.show_terrain(ctx, name)


@router.delete("/{terrain_id:id}", response_model=terrains.TerrainDeleted, responses=responses(404, 409, 422),
               **WRITE_ROUTE, summary="Delete a terrain no plan or execution ran on (409 naming those that did; "
                                      "flat is never deleted)")
def delete_terrain(terrain_id: Id, ctx: ContextDep) -> terrains.TerrainDeleted:
    return terrains.delete_terrain(ctx, terrain_id)


# by name as well: each of the two paths then answers the same methods (GET, DELETE), as its Allow header says
@router.delete("/{name:terrain_name}", response_model=terrains.TerrainDeleted, responses=responses(404, 409, 422),
               **WRITE_ROUTE, summary="Delete a terrain by its name (as by its id)")
def delete_terrain_by_name(name: PathName, ctx: ContextDep) -> terrains.TerrainDeleted:
    return terrains.delete_terrain(ctx, name)


@router.post("", status_code=201, response_model=terrains.TerrainView,
             responses=responses(409, 413, 422, 503, rules=terrains.RULE),
             **WRITE_ROUTE, summary="Store a terrain: its segments or a generated course, named or not")
def add_terrain(req: terrains.TerrainRequest, ctx: ContextDep) -> terrains.TerrainView:
    return terrains.add_terrain(ctx, req)
