from typing import Annotated, Iterator

import anyio
from fastapi import APIRouter, Query
from fastapi.responses import StreamingResponse

from db.records import EXPORT_COLUMNS
from service.api.deps import ContextDep
from service.api.errors import file_response, responses
from service.api.rate_limits import rate_limited
from service.usecases.fields import Id
from service.csvio import csv_lines
from service.usecases import inspection

router = APIRouter(tags=["table"])


@router.get("/fixed-points", response_model=list[inspection.FixedPointView], responses=responses(404, 422),
            summary="The limit cycles in the store")
def fixed_points(ctx: ContextDep, query: Annotated[inspection.FixedPointsQuery, Query()]) -> list:
    return inspection.fixed_points(ctx, query)


@router.get("/fixed-points/{fixed_point_id:id}", response_model=inspection.FixedPointView,
            responses=responses(404, 422), summary="One limit cycle")
def fixed_point(fixed_point_id: Id, ctx: ContextDep) -> inspection.FixedPointView:
    return inspection.fixed_point(ctx, fixed_point_id)


@router.get("/samples", response_model=inspection.SamplesPage,
            responses=responses(404, 422, rules=inspection.RowsFilter.RULE),
            summary="Rows of the optimisation table, filtered and paginated")
def samples(ctx: ContextDep, query: Annotated[inspection.SamplesQuery, Query()]) -> inspection.SamplesPage:
    return inspection.samples(ctx, query)


@router.get("/samples.csv", summary="The optimisation table joined with its fixed points, as CSV",
            response_class=StreamingResponse, dependencies=[rate_limited("export")],
            responses={**file_response("text/csv"), **responses(404, 422, rules=inspection.RowsFilter.RULE)})
def samples_csv(ctx: ContextDep, query: Annotated[inspection.ExportQuery, Query()]) -> StreamingResponse:
    return _csv(ctx, query, "samples.csv")


@router.get("/jobs/{job_id:id}/samples.csv", summary="One job's rows joined with their fixed points, as CSV",
            response_class=StreamingResponse, dependencies=[rate_limited("export")],
            responses={**file_response("text/csv"), **responses(404, 422, rules=inspection.RowsFilter.RULE)})
def job_samples_csv(job_id: Id, ctx: ContextDep,
                    query: Annotated[inspection.RowsFilter, Query()]) -> StreamingResponse:
    return _csv(ctx, query, f"job-{job_id}-samples.csv", job_id=job_id)


class ClosingStreamingResponse(StreamingResponse):
    """A StreamingResponse that closes its iterator when the response ends, however it ends. Starlette's
    never does: when the client disconnects mid-stream the iterator is dropped unclosed, and its
    `finally` (an export's slot released) runs only once the garbage collector finds it (a reference
    cycle through the cancelled stream's traceback: minutes, or never while nothing else allocates)."""

    def __init__(self, content: Iterator, *, sources: tuple[Iterator, ...] = (), **options):
        super().__init__(content, **options)
        self.sources = (content, *sources)  # the generators content reads from, closed after it

    async def __call__(self, scope, receive, send) -> None:
        try:
            await super().__call__(scope, receive, send)
        finally:
            with anyio.CancelScope(shield=True):  # the stream may have been cancelled: close it anyway
                await self.body_iterator.aclose()
                for source in self.sources:  # in a worker thread: closing ends a page read from the store
                    await anyio.to_thread.run_sync(source.close)


def _csv(ctx, query: inspection.RowsFilter, filename: str, job_id: int | None = None) -> StreamingResponse:
    rows = inspection.export_rows(ctx, query, job_id=job_id)  # checked (404) before the response starts
    return ClosingStreamingResponse(csv_lines(EXPORT_COLUMNS, rows), sources=(rows,), media_type="text/csv",
                                    headers={"Content-Disposition": f'attachment; filename="{filename}"'})
