from fastapi import APIRouter

from service.api.deps import ContextDep
from service.api.errors import responses
from service.api.access import ReadAccess
from service.api.rate_limits import rate_limited
from service.usecases import inspection

router = APIRouter(tags=["health"])


@router.get("/health", response_model=inspection.Health, summary="Liveness: answered from memory, no table read")
async def health(ctx: ContextDep) -> inspection.Health:  # async: it never waits for a worker thread
    return inspection.health(ctx)


@router.get("/stats", response_model=inspection.Stats, responses=responses(401, 422, 429),
            dependencies=[ReadAccess, rate_limited("stats")],  # every table counted: a read like the others
            summary="Row counts of every table, jobs by status, the latest policy")
def stats(ctx: ContextDep) -> inspection.Stats:
    return inspection.stats(ctx)
