import io

from fastapi import APIRouter, Query
from fastapi.responses import StreamingResponse

from db.store import EXPORT_COLUMNS, isoformat
from service.api.deps import StoreDep
from service.csvio import write_csv

router = APIRouter(tags=["table"])


@router.get("/fixed-points", summary="The limit cycles in the store")
def fixed_points(store: StoreDep, job_id: int | None = None) -> list[dict]:
    return [{k: isoformat(v) for k, v in fp.items()} for fp in store.fixed_points(job_id=job_id)]


@router.get("/samples", summary="Rows of the optimisation table, filtered and paginated")
def samples(store: StoreDep, job_id: int | None = None, fixed_point_id: int | None = None,
            feasible: bool | None = None, limit: int = Query(100, ge=1, le=1000),
            offset: int = Query(0, ge=0)) -> dict:
    rows = store.samples(job_id=job_id, fixed_point_id=fixed_point_id, feasible=feasible, limit=limit, offset=offset)
    total = store.count_samples(job_id=job_id, fixed_point_id=fixed_point_id, feasible=feasible)
    return {"total": total, "limit": limit, "offset": offset,
            "items": [{k: isoformat(v) for k, v in r.items()} for r in rows]}


@router.get("/samples.csv", summary="The optimisation table joined with its fixed points, as CSV",
            response_class=StreamingResponse, responses={200: {"content": {"text/csv": {}}}})
def samples_csv(store: StoreDep, job_id: int | None = None, feasible: bool | None = None) -> StreamingResponse:
    buf = io.StringIO()
    write_csv(buf, EXPORT_COLUMNS, store.export_rows(job_id=job_id, feasible=feasible))
    return StreamingResponse(iter([buf.getvalue()]), media_type="text/csv",
                             headers={"Content-Disposition": 'attachment; filename="samples.csv"'})
