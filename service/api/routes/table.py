from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import StreamingResponse

from db.records import EXPORT_COLUMNS
from service.api.deps import ContextDep
from service.api.errors import responses
from service.csvio import csv_lines
from service.usecases import inspection

router = APIRouter(tags=["table"])


@router.get("/fixed-points", response_model=list[inspection.FixedPointView], responses=responses(404, 422),
            summary="The limit cycles in the store")
def fixed_points(ctx: ContextDep, query: Annotated[inspection.FixedPointsQuery, Query()]) -> list:
    return inspection.fixed_points(ctx, query)


@router.get("/samples", response_model=inspection.SamplesPage, responses=responses(404, 422),
            summary="Rows of the optimisation table, filtered and paginated")
def samples(ctx: ContextDep, query: Annotated[inspection.SamplesQuery, Query()]) -> inspection.SamplesPage:
    return inspection.samples(ctx, query)


@router.get("/samples.csv", summary="The optimisation table joined with its fixed points, as CSV",
            response_class=StreamingResponse, responses={200: {"content": {"text/csv": {}}}, **responses(404, 422)})
def samples_csv(ctx: ContextDep, query: Annotated[inspection.ExportQuery, Query()]) -> StreamingResponse:
    rows = inspection.export_rows(ctx, query)  # checked (404) before the response starts
    return StreamingResponse(csv_lines(EXPORT_COLUMNS, rows), media_type="text/csv",
                             headers={"Content-Disposition": 'attachment; filename="samples.csv"'})
