from fastapi import APIRouter, HTTPException

from db.store import isoformat
from service.api.deps import StoreDep
from service.api.schemas import PolicyInfo

router = APIRouter(prefix="/policies", tags=["policies"])


def _out(p: dict) -> dict:
    return {k: isoformat(v) for k, v in p.items() if k != "checkpoint"}


@router.get("", response_model=list[PolicyInfo], summary="Trained policies, newest first")
def list_policies(store: StoreDep) -> list[dict]:
    return [_out(p) for p in store.list_policies()]


@router.get("/latest", response_model=PolicyInfo, summary="The policy the planner uses now")
def latest_policy(store: StoreDep) -> dict:
    p = store.get_policy(None)
    if p is None:
        raise HTTPException(status_code=404, detail="no policy has been trained yet")
    return _out(p)
