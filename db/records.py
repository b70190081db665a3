"""Typed records the store hands out: plain frozen dataclasses, so that nothing outside db/
touches an ORM object or a session, and a status is an enum rather than a string."""

from __future__ import annotations

from dataclasses import dataclass, fields
from datetime import datetime
from enum import Enum
from typing import Any, NamedTuple

from db import PAPER_ROBOT_ID
from db.record_base import Record, _from_orm, aware  # noqa: F401 (aware: the records' times, for the repositories)
from db.robot_spec import ROBOT_NAME_MAX, RobotRecord, robot_columns  # noqa: F401 (records of the robots table)
from db.terrain_spec import TerrainRecord, segments_key  # noqa: F401 (records of the terrains table)


class JobKind(str, Enum):
    OPTIMISE = "optimise"
    TRAIN = "train"
    EXECUTE = "execute"  # an execution too long to hold a request (service.usecases.executions)
    FUNNELS = "funnels"  # verified regions of attraction of a policy (workers.funnels)


class JobStatus(str, Enum):
    QUEUED = "queued"
    RUNNING = "running"
    COMPLETED = "completed"
    FAILED = "failed"
    CANCELLED = "cancelled"

    @property
    def active(self) -> bool:
        """Queued or running: a job whose rows may still change."""
        return self in (JobStatus.QUEUED, JobStatus.RUNNING)

    @property
    def finished(self) -> bool:
        return not self.active


@dataclass(frozen=True)
class JobRecord(Record):
    id: int
    kind: JobKind
    status: JobStatus
    parameters: dict
    n_total: int
    n_done: int
    n_infeasible: int  # rows done but not feasible
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    updated_at: datetime
    error: str | None
    result: dict | None
    runner: str | None  # the process driving it
    heartbeat_at: datetime | None  # when its driver last said it is alive
    provenance: dict | None  # the code version and machine it was submitted with
    robot_id: int = PAPER_ROBOT_ID  # the robot it belongs to (migration 0012)

    @property
    def progress(self) -> float:
        return self.n_done / self.n_total if self.n_total else 0.0

    @classmethod
    def from_orm(cls, obj) -> "JobRecord":
        return _from_orm(cls, obj, kind=JobKind(obj.kind), status=JobStatus(obj.status))


@dataclass(frozen=True)
class FixedPointRecord(Record):
    id: int
    xdot: float
    y: float
    theta_star: float
    cycle_mcot: float  # the limit cycle's cost of transport
    params_key: str
    params: dict
    created_at: datetime
    robot_id: int = PAPER_ROBOT_ID  # the robot it belongs to (migration 0012)
    cycle_version: str | None = None  # the method that found theta* (migration 0014; NULL before it)


@dataclass(frozen=True)
class SolvedSample:
    """The fields of one row of the optimisation table that a solve produces: written here once.

    workers.trajopt.SolveResult extends it, SampleRecord is it with the row's ids, ExportRow and
    SAMPLE_COLUMNS are derived from it, and a test checks the ORM model and the view against it."""

    ic_index: int
    level: float | None
    angle_index: int | None
    xdot: float
    y: float
    theta: float
    p_c: float
    p_r: float
    next_xdot: float | None
    next_y: float | None
    v_k: float
    v_next: float | None
    step_mcot: float | None  # the cost of this step under this control (None unless feasible)
    feasible: bool
    status: str  # a workers.trajopt.SolveStatus value
    message: str
    nit: int
    nfev: int
    solve_time: float


#: The columns a solve fills.
SOLVED_COLUMNS: tuple[str, ...] = tuple(f.name for f in fields(SolvedSample))
#: The columns of a sample that a Ray task returns per row: the solve's and the worker that ran it.
SAMPLE_COLUMNS: tuple[str, ...] = SOLVED_COLUMNS + ("worker",)


@dataclass(frozen=True)
class SampleRecord(SolvedSample, Record):
    """A stored row: the solved fields, its ids, and its fixed point's coordinates so a row reads on its own."""

    id: int
    job_id: int
    fixed_point_id: int
    worker: str | None
    created_at: datetime
    fixed_xdot: float
    fixed_y: float

    @classmethod
    def from_orm(cls, obj, *, fixed_xdot: float, fixed_y: float) -> "SampleRecord":
        return _from_orm(cls, obj, fixed_xdot=fixed_xdot, fixed_y=fixed_y)


@dataclass(frozen=True)
class PolicyRecord(Record):
    id: int
    created_at: datetime
    train_job_id: int | None  # the training job that made it
    trained_on: list[int] | None  # the optimisation jobs whose rows it was fitted to
    sha256: str
    path: str | None
    n_rows: int
    meta: dict
    valid: bool
    checkpoint: bytes | None = None  # only when asked for (it is the largest column)
    robot_id: int = PAPER_ROBOT_ID  # the robot it belongs to (migration 0012)

    @classmethod
    def from_orm(cls, obj, *, with_checkpoint: bool) -> "PolicyRecord":
        return _from_orm(cls, obj, checkpoint=obj.checkpoint if with_checkpoint else None)


@dataclass(frozen=True)
class PlanRecord(Record):
    id: int
    created_at: datetime
    policy_id: int | None
    found: bool
    status: str
    n_steps: int
    start_xdot: float | None
    start_y: float | None
    goal_xdot: float | None
    goal_y: float | None
    planner: str | None
    anonymous: bool  # made without the token: kept up to HOPPER_PLAN_LOG_MAX
    request: dict | None  # None in listings (they read no JSON payload)
    result: dict | None
    robot_id: int = PAPER_ROBOT_ID  # the robot it belongs to (migration 0012)
    terrain_id: int | None = None  # the terrain it was planned on; None: flat (migration 0013)
    start_x: float | None = None  # a terrain plan's start X and goal_x; None on flat ground (migration 0015)
    goal_x: float | None = None
    elapsed_ms: float | None = None  # its planning time (ms), the result's (migration 0017)

    @property
    def start(self) -> tuple[float, float] | None:
        return None if self.start_xdot is None else (self.start_xdot, self.start_y)

    @property
    def goal(self) -> tuple[float, float] | None:
        return None if self.goal_xdot is None else (self.goal_xdot, self.goal_y)

    @classmethod
    def from_orm(cls, obj, *, with_payload: bool = True) -> "PlanRecord":
        return _from_orm(cls, obj, **({} if with_payload else {"request": None, "result": None}))


@dataclass(frozen=True)
class ExecutionRecord(Record):
    id: int
    created_at: datetime
    plan_id: int
    policy_id: int | None
    controller: str
    n_trials: int
    success_rate: float
    parameters: dict
    summary: dict
    trials: list | None  # None in listings
    job_id: int | None = None  # the execute job that stored it; None: run in a request
    robot_id: int = PAPER_ROBOT_ID  # the robot it belongs to (migration 0012)
    terrain_id: int | None = None  # the terrain it ran on (its plan's); None: flat (migration 0013)

    @classmethod
    def from_orm(cls, obj, *, with_trials: bool = True) -> "ExecutionRecord":
        return _from_orm(cls, obj, **({} if with_trials else {"trials": None}))


#: One sample joined with its fixed point: the rows of `hopper db export` and GET /samples.csv
#: (the fixed point first, then SAMPLE_COLUMNS).
ExportRow = NamedTuple("ExportRow", [("job_id", int), ("fixed_xdot", float), ("fixed_y", float),
                                     ("theta_star", float)]
                       + [(f.name, f.type) for f in fields(SolvedSample)] + [("worker", "str | None")])
ExportRow.__doc__ = "One sample joined with its fixed point (the fixed point's columns, then SAMPLE_COLUMNS)."
EXPORT_COLUMNS: tuple[str, ...] = ExportRow._fields


def as_dict(record: Any) -> dict:
    """A record as a dict of its fields (enums stay enums)."""
    if isinstance(record, tuple) and hasattr(record, "_asdict"):
        return record._asdict()
    return {f.name: getattr(record, f.name) for f in fields(record)}


@dataclass(frozen=True)
class BenchmarkRecord(Record):
    id: int
    created_at: datetime
    policy_id: int | None
    parameters: dict
    n_runs: int
    robot_id: int = PAPER_ROBOT_ID  # the robot it belongs to (migration 0012)


@dataclass(frozen=True)
class BenchmarkRunRecord(Record):
    id: int
    benchmark_id: int
    plan_id: int | None
    planner: str
    scenario: str
    seed: int
    status: str
    found: bool
    n_steps: int
    elapsed_ms: float
    tree_size: int


@dataclass(frozen=True)
class FunnelLevel:
    """One fixed point's verified level c* and the evidence for it: what a funnels job computes
    (workers/funnels.py, FunnelResult) and the store keeps (FunnelRecord), declared once."""

    controller: str
    fixed_xdot: float
    fixed_y: float
    c: float
    c_star: float
    n: int
    n_within: int
    n_met_within: int
    lower_bound: float
    share_met: float
    share_strict: float
    v_floor: float
    seed: int
    alpha: float
    confidence: float
    target: float
    method: str
    failures: list  # [xdot, y, v_k, v_next or None], the first MAX_FAILURES_KEPT

    @property
    def fixed_point(self) -> tuple[float, float]:
        return (self.fixed_xdot, self.fixed_y)

    @property
    def n_failures(self) -> int:
        """Sampled states that failed the condition (the stored failures are capped; this is not)."""
        return self.n - int(round(self.share_met * self.n))


@dataclass(frozen=True)
class FunnelRecord(FunnelLevel, Record):
    id: int
    created_at: datetime
    policy_id: int
    job_id: int | None
    robot_id: int = PAPER_ROBOT_ID  # the robot it belongs to (migration 0012)
