"""Request and response bodies of the REST API: what a request may send, what a response shows."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from service.planning.rrt import PLANNERS, PlanningBox

Finite = Annotated[float, Field(allow_inf_nan=False)]
BOX = PlanningBox()
L0 = 1.0


class PlanRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    start: tuple[Finite, Finite] = Field(description="apex state (xdot m/s, y m) to start from",
                                         examples=[[2.0, 1.3]])
    goal: tuple[Finite, Finite] = Field(description="apex state (xdot m/s, y m) to reach", examples=[[5.0, 1.3]])
    seed: int | None = Field(default=None, description="seed of the random samples (default 0)")
    max_nodes: int = Field(default=1000, ge=1, le=10000, description="N_p: iterations of Algorithm 1")
    planner: Literal["rrt", "rrt-goal"] | None = Field(default=None,
                                                       description=f"one of {PLANNERS}; default rrt-goal")
    include_tree: bool = False
    verify: bool = Field(default=False, description="re-simulate the plan with the accurate reference path")

    @field_validator("start", "goal")
    @classmethod
    def _inside_box(cls, v):
        if not BOX.contains(v):
            raise ValueError(f"must lie in the planning box xdot in [{BOX.xdot[0]}, {BOX.xdot[1]}], "
                             f"y in [{BOX.y[0]}, {BOX.y[1]}]; got {list(v)}")
        if v[1] <= L0:
            raise ValueError(f"apex height must be above the leg length l0 = {L0} m; got y = {v[1]}")
        return v


class PlanStep(BaseModel):
    state: list[float]
    fixed_point: list[float]
    control: list[float] = Field(description="(theta rad, P_c N, P_r N)")
    next_state: list[float]
    v_next: float = Field(description="V(next_state; fixed_point)")
    v_goal: float = Field(description="V(next_state; goal)")


class PlanResponse(BaseModel):
    id: int
    found: bool
    status: str
    message: str
    n_steps: int
    tree_size: int
    policy_id: int | None
    planner: str
    elapsed_ms: float
    steps: list[PlanStep]
    closest: dict | None = None
    tree: list[dict] | None = None
    verification: dict | None = None


class OptimiseJobRequest(BaseModel):
    """The parameters of `hopper optimise`."""

    model_config = ConfigDict(extra="forbid")

    paper: bool = False
    fixed_points: list[tuple[Finite, Finite]] = Field(default_factory=list)
    grid: tuple[int, int] = Field(default=(5, 21), description="levels x angles")
    levels: list[Finite] | None = Field(default=None, description="explicit grid levels (with grid's angles)")
    random: int | None = Field(default=None, ge=1, description="random initial conditions per fixed point")
    seed: int = 0
    alpha: float = Field(default=0.9, ge=0.0, le=1.0)
    max_force: float = Field(default=10000.0, gt=0.0)
    chunk_size: int = Field(default=35, ge=1, le=10000)


class TrainJobRequest(BaseModel):
    """The parameters of `hopper train`."""

    model_config = ConfigDict(extra="forbid")

    job_ids: list[int] = Field(default_factory=list)
    seed: int = 0
    epochs: int = Field(default=1500, ge=1, le=100000)
    ensemble: int = Field(default=3, ge=1, le=20, description="networks averaged")


class JobAccepted(BaseModel):
    job_id: int
    status: str
    kind: str


class Job(BaseModel):
    id: int
    kind: str
    status: str
    parameters: dict
    n_total: int
    n_done: int
    n_failed: int
    progress: float
    created_at: str | None
    started_at: str | None
    finished_at: str | None
    updated_at: str | None
    error: str | None
    result: dict | None


class PolicyInfo(BaseModel):
    id: int
    created_at: str | None
    sha256: str
    n_rows: int
    job_id: int | None
    path: str | None
    valid: bool
    meta: dict
