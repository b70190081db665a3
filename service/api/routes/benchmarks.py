import threading
from typing import Annotated

from fastapi import APIRouter, Query, Request

from service.api.deps import ContextDep, in_turn
from service.api.errors import responses
from service.api.rate_limits import computing_write_route
from service.usecases import benchmarks
from service.usecases.fields import Id
from service.usecases.robots import RobotName

router = APIRouter(prefix="/benchmarks", tags=["benchmarks"])


@router.post("", status_code=201, response_model=benchmarks.BenchmarkReport, responses=responses(404, 422, 503),
             **computing_write_route("benchmark"),
             summary="Run planners x scenarios x seeds (at most 200 runs), store every run as a plan, and compare them")
async def run_benchmark(req: benchmarks.BenchmarkRequest, ctx: ContextDep, request: Request) -> benchmarks.BenchmarkReport:
    stop = threading.Event()  # set when the client disconnects: the runs stop, the slot is freed
    return await in_turn(request, lambda: benchmarks.run_benchmark(ctx, req, stop=stop), stop=stop)


@router.get("", response_model=list[benchmarks.BenchmarkView], responses=responses(404, 422),
            summary="Stored benchmarks, newest first")
def list_benchmarks(ctx: ContextDep, robot: Annotated[RobotName | None, Query(
        description="only this robot's benchmarks (default: every robot's)")] = None) -> list[benchmarks.BenchmarkView]:
    return benchmarks.list_benchmarks(ctx, robot=robot)


@router.get("/scenarios", response_model=list[str], summary="The scenarios a benchmark may name")
def scenarios() -> list[str]:
    return benchmarks.SCENARIO_NAMES


@router.get("/{benchmark_id:id}", response_model=benchmarks.BenchmarkReport, responses=responses(404, 422),
            summary="A benchmark: each planner's outcomes by status, medians, and every run")
def get_benchmark(benchmark_id: Id, ctx: ContextDep) -> benchmarks.BenchmarkReport:
    return benchmarks.benchmark_report(ctx, benchmark_id)
