"""Planner benchmarks, in the manner of OMPL's Planner Arena: planners x scenarios x seeds, every run
a stored plan, compared by steps, planning time and tree size, with the outcomes by status."""

from __future__ import annotations

import threading
from typing import Callable, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from db.records import BenchmarkRecord, BenchmarkRunRecord
from service.planning.planners import PLANNERS, PlannerName
from service.usecases.context import Context
from service.usecases.errors import Abandoned, InvalidRequest, NotFound
from service.usecases.fields import JsonId, Number, Whole, view_of
from service.usecases.robots import ROBOT_FIELD, RobotName, require_robot, robot_id_of
from workers.model.robot import PAPER, Robot, map_state
from workers.reference_data import PAPER_SCENARIOS


def scenario_name(start, goal) -> str:
    return f"({start[0]:g}, {start[1]:g}) -> ({goal[0]:g}, {goal[1]:g})"


#: The paper's four scenarios (Fig. 6 and 7), by name.
SCENARIOS = {scenario_name(s, g): (tuple(s), tuple(g)) for s, g, _steps in PAPER_SCENARIOS}
SCENARIO_NAMES = list(SCENARIOS)
ScenarioName = Literal[tuple(SCENARIO_NAMES)]
def scenario_on(name: str, robot: Robot = PAPER) -> tuple[tuple[float, float], tuple[float, float]]:
    """The scenario's start and goal on `robot`: the paper's states, mapped onto another robot (map_state)."""
    start, goal = SCENARIOS[name]
    if robot == PAPER:
        return start, goal
    return map_state(start, PAPER, robot), map_state(goal, PAPER, robot)


#: The most runs one benchmark may ask for (it is answered in its request); a server may allow fewer
#: (HOPPER_MAX_BENCHMARK_RUNS).
MAX_RUNS = 200


class BenchmarkRequest(BaseModel):

    # sst by name only: it improves until its whole time budget, where the others stop at their first plan
    robot: RobotName = ROBOT_FIELD
    planners: list[PlannerName] = Field(default_factory=lambda: [p for p in PLANNERS if p != "sst"], min_length=1,
                                        max_length=10)
    scenarios: list[ScenarioName] = Field(default_factory=lambda: list(SCENARIO_NAMES), min_length=1, max_length=20,
                                          description="scenario names (GET /benchmarks/scenarios): the paper's four "
                                                      "by default (on another robot, mapped onto it at the same Froude "
                                                      "number and relative height)")
    seeds: Whole(ge=1, le=100) = Field(5, description="seeds 0..N-1 per planner and scenario")
    max_nodes: Whole(ge=1, le=10_000) = 1000
    time_budget_ms: Number(gt=0, le=10_000) = Field(2000.0, description="per run")
    policy_id: JsonId | None = None

    model_config = ConfigDict(extra="forbid", json_schema_extra={
        "description": "Planners x scenarios x seeds. The runs (distinct planners x distinct scenarios x seeds) "
                       "must fit the server's HOPPER_MAX_BENCHMARK_RUNS (at most 200), and runs x time_budget_ms its "
                       "HOPPER_MAX_BENCHMARK_SECONDS (120 s by default), else 422."})

    def n_runs(self) -> int:
        return len(set(self.planners)) * len(set(self.scenarios)) * self.seeds


#: One run as stored, less its row ids; the pages and `hopper benchmark` read these.
BenchmarkRun = view_of(BenchmarkRunRecord, "BenchmarkRun", doc="One planner on one scenario with one seed: its "
                       "plan's id and outcome.", exclude=("id", "benchmark_id"))


class PlannerSummary(BaseModel):
    """One planner's runs: counts by status, and the distributions a box plot draws."""

    planner: str
    runs: int
    failures: int = Field(description="runs that found no plan")
    by_status: dict[str, int]
    median_steps: float | None = Field(description="over the runs that found a plan")
    median_ms: float
    median_tree_size: float


BenchmarkView = view_of(BenchmarkRecord, "BenchmarkView", doc="A stored benchmark: its parameters, policy and runs.")


class BenchmarkReport(BenchmarkView):
    planners: list[PlannerSummary]
    runs: list[BenchmarkRun]


def _median(xs) -> float | None:
    return float(np.median(xs)) if len(xs) else None


def summarise(runs: list[BenchmarkRun]) -> list[PlannerSummary]:
    out = []
    for name in dict.fromkeys(r.planner for r in runs):
        mine = [r for r in runs if r.planner == name]
        by_status: dict[str, int] = {}
        for r in mine:
            by_status[r.status] = by_status.get(r.status, 0) + 1
        out.append(PlannerSummary(planner=name, runs=len(mine), failures=sum(not r.found for r in mine),
                                  by_status=by_status, median_steps=_median([r.n_steps for r in mine if r.found]),
                                  median_ms=_median([r.elapsed_ms for r in mine]),
                                  median_tree_size=_median([r.tree_size for r in mine])))
    return out


def run_benchmark(ctx: Context, req: BenchmarkRequest, *, on_run: Callable[[BenchmarkRun], None] | None = None,
                  stop: threading.Event | None = None) -> BenchmarkReport:
    """Every (planner, scenario, seed) planned through the plan use case (so each run is a logged plan,
    reopenable on the plan page), then stored as one benchmark.

    stop: once set (the client went away), the run under way ends at once and Abandoned is raised: no
    benchmark is stored, and its computing slot is free (a gone client's benchmark held both for 18 s)."""
    from service.usecases.plans import make_plan, plan_request

    limit = min(ctx.settings.max_benchmark_runs, MAX_RUNS)
    if req.n_runs() > limit:
        raise InvalidRequest(f"{req.n_runs()} runs (planners x scenarios x seeds); the most one benchmark may have "
                             f"here is {limit} (HOPPER_MAX_BENCHMARK_RUNS)")
    asked_s = req.n_runs() * req.time_budget_ms / 1000
    if asked_s > ctx.settings.max_benchmark_seconds:  # a request holds its computing slot for all of it
        raise InvalidRequest(f"{req.n_runs()} runs of up to {req.time_budget_ms:g} ms each may plan for {asked_s:g} s; "
                             f"the most one benchmark may here is {ctx.settings.max_benchmark_seconds:g} s "
                             f"(HOPPER_MAX_BENCHMARK_SECONDS): fewer runs or a smaller time_budget_ms")
    robot_id, robot = require_robot(ctx, req.robot)
    # NotFound before any run when there is no policy; another robot's: Conflict
    policy = ctx.policies.get(req.policy_id, robot_id=robot_id, robot_name=robot.name)
    runs = []
    for planner in dict.fromkeys(req.planners):
        for name in dict.fromkeys(req.scenarios):
            start, goal = scenario_on(name, robot)
            for seed in range(req.seeds):
                if stop is not None and stop.is_set():
                    raise Abandoned(f"the client went away after {len(runs)} of {req.n_runs()} runs: stopped")
                out = make_plan(ctx, plan_request(robot=robot.name, start=start, goal=goal, seed=seed, planner=planner,
                                                 max_nodes=req.max_nodes, time_budget_ms=req.time_budget_ms,
                                                 policy_id=policy.policy_id), stop=stop)
                run = BenchmarkRun(plan_id=out.id, planner=planner, scenario=name, seed=seed, status=out.status,
                                   found=out.found, n_steps=out.n_steps, elapsed_ms=out.elapsed_ms,
                                   tree_size=out.tree_size)
                if stop is not None and stop.is_set():  # the run was cut short: not a run of the benchmark
                    raise Abandoned(f"the client went away after {len(runs)} of {req.n_runs()} runs: stopped")
                runs.append(run)
                if on_run is not None:
                    on_run(run)
    bid = ctx.store.benchmarks.add(parameters=req.model_dump(mode="json"), policy_id=policy.policy_id,
                                   runs=[r.model_dump() for r in runs], robot_id=robot_id)
    return benchmark_report(ctx, bid)


def list_benchmarks(ctx: Context, limit: int = 100, offset: int = 0, robot: str | None = None) -> list[BenchmarkView]:
    robot_id = robot_id_of(ctx, robot)
    return [BenchmarkView.model_validate(b) for b in ctx.store.benchmarks.list(limit=limit, offset=offset,
                                                                               robot_id=robot_id)]


def benchmark_report(ctx: Context, benchmark_id: int) -> BenchmarkReport:
    b = ctx.store.benchmarks.get(benchmark_id)
    if b is None:
        raise NotFound(f"no benchmark with id {benchmark_id}")
    runs = [BenchmarkRun.model_validate(r) for r in ctx.store.benchmarks.runs(benchmark_id)]
    return BenchmarkReport(**BenchmarkView.model_validate(b).model_dump(),
                           planners=summarise(runs), runs=runs)


__all__ = ["MAX_RUNS", "SCENARIO_NAMES", "BenchmarkReport", "BenchmarkRequest", "BenchmarkView",
           "benchmark_report", "list_benchmarks", "run_benchmark"]
