from fastapi import APIRouter

from service.api.deps import ContextDep
from service.usecases import inspection

router = APIRouter(tags=["health"])


@router.get("/health", response_model=inspection.Health, summary="Liveness and the state of the store")
def health(ctx: ContextDep) -> inspection.Health:
    return inspection.health(ctx)
