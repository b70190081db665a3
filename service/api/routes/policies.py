from typing import Annotated

from fastapi import APIRouter, Query

from service.api.deps import ContextDep
from service.api.errors import responses
from service.usecases.fields import Id
from service.usecases import inspection

router = APIRouter(prefix="/policies", tags=["policies"])


@router.get("", response_model=inspection.PoliciesPage, responses=responses(422), summary="Trained policies, newest first")
def list_policies(ctx: ContextDep, query: Annotated[inspection.PoliciesQuery, Query()]) -> inspection.PoliciesPage:
    return inspection.list_policies(ctx, query)


@router.get("/{policy_id:id}", response_model=inspection.PolicyView, summary="One trained policy",
            responses=responses(404, 422))
def get_policy(policy_id: Id, ctx: ContextDep) -> inspection.PolicyView:
    return inspection.policy(ctx, policy_id)


@router.get("/latest", response_model=inspection.PolicyView, summary="The policy the planner uses now",
            responses=responses(404))
def latest_policy(ctx: ContextDep) -> inspection.PolicyView:
    return inspection.latest_policy(ctx)
