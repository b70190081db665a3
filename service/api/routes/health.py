from fastapi import APIRouter

from service.api.deps import StoreDep

router = APIRouter(tags=["health"])


@router.get("/health", summary="Liveness and the state of the store")
def health(store: StoreDep) -> dict:
    st = store.stats()
    return {"status": "ok", "database": store.dialect, "revision": st["revision"],
            "latest_policy_id": store.latest_policy_id(), "jobs_by_status": st["jobs_by_status"]}
