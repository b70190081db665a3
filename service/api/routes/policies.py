from fastapi import APIRouter

from service.api.deps import ContextDep
from service.api.errors import responses
from service.usecases import inspection

router = APIRouter(prefix="/policies", tags=["policies"])


@router.get("", response_model=list[inspection.PolicyView], summary="Trained policies, newest first")
def list_policies(ctx: ContextDep) -> list[inspection.PolicyView]:
    return inspection.list_policies(ctx)


@router.get("/latest", response_model=inspection.PolicyView, summary="The policy the planner uses now",
            responses=responses(404))
def latest_policy(ctx: ContextDep) -> inspection.PolicyView:
    return inspection.latest_policy(ctx)
