"""A benchmark, an execution or a plan given a `stop` that is set (the REST API sets it when the client
disconnects: tests/service/api/test_security_abandoned.py) ends: nothing stored of a benchmark or an
execution, and a plan's search ends as if its budget were spent."""

import threading

import pytest

from service.planning.termination import Termination
from service.usecases import executions, plans
from service.usecases.benchmarks import BenchmarkRequest, run_benchmark
from service.usecases.errors import Abandoned


def test_a_stopped_benchmark_or_execution_stores_nothing_and_a_stopped_plan_ends_at_once(ctx, trained):
    stop = threading.Event()
    stop.set()
    with pytest.raises(Abandoned, match="0 of 4 runs"):
        run_benchmark(ctx, BenchmarkRequest(planners=["rrt"], seeds=1), stop=stop)
    assert ctx.store.benchmarks.list() == [] and ctx.store.plans.count() == 0
    plan = plans.make_plan(ctx, plans.PlanRequest(start=(2, 1.3), goal=(5, 1.3), seed=0))
    with pytest.raises(Abandoned, match="1 of 5 trials"):
        executions.execute_plan(ctx, plan.id, executions.ExecutionRequest(trials=5, plant="fast"), stop=stop)
    assert ctx.store.executions.count() == 0
    term = Termination(max_nodes=10_000, time_budget_ms=10_000, stop=stop)
    term.start()
    assert term.out_of_time()  # the planners' loops end on their next check
    cut = plans.make_plan(ctx, plans.PlanRequest(start=(2, 1.3), goal=(6.5, 1.9), seed=0, planner="sst",
                                                 time_budget_ms=10_000, max_nodes=10_000), stop=stop)
    assert cut.status == "time_budget_exceeded" and cut.tree_size <= 2
