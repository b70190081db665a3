"""What a job request may say: the optimisation and training requests and the job listing's query.
Every rule on a request is stated here, in the schema, and checked by the model."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from db.records import JobKind, JobStatus
from service.usecases.fields import Finite, Flag, JsonId, Number, OneStepLaw, PageQuery, Pair, Seed, Whole
from service.usecases.robots import ROBOT_FIELD, RobotName
from workers.jobspec import (DEFAULT_ALPHA, DEFAULT_CHUNK_SIZE, DEFAULT_FUNNEL_METHOD, DEFAULT_FUNNEL_SAMPLES,
                             DEFAULT_GRADIENTS, DEFAULT_MAX_FORCE, DEFAULT_SOLVER, DEFAULT_THETA_BOUNDS, MAX_CHUNK_SIZE,
                             MAX_FORCE_LIMIT, THETA_LIMIT, TrainConfig, default_fixed_points)
from workers.model.robot import PAPER, Robot
from workers.reference_data import PAPER_GRID
from workers.sampler import Sampler, requested_sampler

#: The most fixed points one job may name (each is checked for a limit cycle before it is stored).
MAX_FIXED_POINTS = 1000

Theta = Annotated[Finite, Field(gt=-THETA_LIMIT, lt=THETA_LIMIT)]
#: Points along one axis of a fixed grid (the grid's product is bounded too, by MAX_FIXED_POINTS).
GridCount = Whole(ge=1, le=MAX_FIXED_POINTS)


class FixedGrid(BaseModel):
    """A grid of fixed points: n_xdot velocities in [xdot_lo, xdot_hi] x n_y heights in [y_lo, y_hi]."""

    model_config = ConfigDict(extra="forbid")

    xdot: tuple[Finite, Finite, GridCount] = Field(description="(lo, hi, n): n velocities from lo to hi, lo <= hi")
    y: tuple[Finite, Finite, GridCount] = Field(description="(lo, hi, n): n heights from lo to hi, lo <= hi")

    @model_validator(mode="after")
    def _counts(self):
        for name, (lo, hi, n) in (("xdot", self.xdot), ("y", self.y)):
            if not 1 <= n <= MAX_FIXED_POINTS:
                raise ValueError(f"{name}: the number of points must lie in [1, {MAX_FIXED_POINTS}], got {n}")
            if lo > hi:
                raise ValueError(f"{name}: lo {lo:g} > hi {hi:g}")
        if self.xdot[2] * self.y[2] > MAX_FIXED_POINTS:
            raise ValueError(f"{self.xdot[2]} x {self.y[2]} fixed points: the most a job may have is {MAX_FIXED_POINTS}")
        return self

    def points(self) -> list[tuple[float, float]]:
        import numpy as np

        return [(float(a), float(b)) for a in np.linspace(self.xdot[0], self.xdot[1], self.xdot[2])
                for b in np.linspace(self.y[0], self.y[1], self.y[2])]


class OptimiseJobRequest(BaseModel):
    """The main job: fixed points x initial conditions, each solved for its optimal control."""

    # One object with optional parts (a generated client names it; an anyOf of partial schemas it cannot):
    # the rule that some fixed point must be named is stated in the description and answered with 422.
    model_config = ConfigDict(extra="forbid", json_schema_extra={
        "description": "The main job: fixed points x initial conditions, each solved for its optimal control. At "
                       "least one of paper (true), fixed_points (non-empty) or fixed_grid must name fixed points, "
                       "else 422; so must a limit cycle pass through each of them, which only the server can "
                       "tell (422 naming the point)."})

    robot: RobotName = ROBOT_FIELD
    paper: Flag = Field(False, description="the paper's 7 fixed points (on another robot: mapped onto it at the same "
                                           "Froude number and relative height)")
    fixed_points: list[Pair] = Field(default_factory=list, max_length=MAX_FIXED_POINTS,
                                     description="limit cycles' apex states (xdot m/s, y m)")
    fixed_grid: FixedGrid | None = Field(None, description="a grid of fixed points, added to fixed_points")
    grid: tuple[Whole(ge=1), Whole(ge=1)] = Field(PAPER_GRID, description="levels x angles of the ROA grid")
    levels: list[Finite] | None = Field(None, max_length=1000, description="explicit grid levels in [0, c] (with grid's angles)")
    random: Whole(ge=1) | None = Field(None, description="random initial conditions per fixed point instead of the grid")
    seed: Seed = 0
    alpha: Finite = Field(DEFAULT_ALPHA, ge=0.0, le=1.0, description="required decay V_k+1 <= (1 - alpha) V_k")
    max_force: Finite | None = Field(None, ge=0.0, le=MAX_FORCE_LIMIT, description="upper bound on P_c and P_r (N; "
                                     f"default: the robot's p_c_max and p_r_max, {DEFAULT_MAX_FORCE:g} for the paper's)")
    theta_bounds: tuple[Theta, Theta] | None = Field(None, description="foot angle bounds (rad), lo <= hi; negative: "
                                                     "the foot lands behind the mass (default: the robot's, "
                                                     "{:g},{:g} for the paper's)".format(*DEFAULT_THETA_BOUNDS))
    gradients: Literal["exact", "fd"] = Field(DEFAULT_GRADIENTS, description="exact: forward sensitivities of the "
                                              "model; fd: forward differences")
    chunk_size: Whole(ge=1, le=MAX_CHUNK_SIZE) = Field(DEFAULT_CHUNK_SIZE, description="initial conditions per Ray task")
    solver: Literal["neighbour", "legacy"] = Field(DEFAULT_SOLVER, description="neighbour: each initial condition "
                                                   "warm started from its solved nearest neighbour; legacy: every one "
                                                   "cold (the code before warm starts)")

    @model_validator(mode="after")
    def _shape(self):
        if self.theta_bounds is not None and self.theta_bounds[0] > self.theta_bounds[1]:
            raise ValueError(f"theta_bounds: lo {self.theta_bounds[0]:g} > hi {self.theta_bounds[1]:g}")
        if self.grid[0] < 1 or self.grid[1] < 1:
            raise ValueError(f"grid needs at least 1 level and 1 angle, got {self.grid[0]}x{self.grid[1]}")
        if not (self.paper or self.fixed_points or self.fixed_grid):
            raise ValueError("give --paper, --fixed-point or --fixed-grid (in JSON: paper, fixed_points or fixed_grid)")
        return self

    def all_fixed_points(self, robot: Robot = PAPER) -> list[tuple[float, float]]:
        fps = [(float(a), float(b)) for a, b in self.fixed_points]
        if self.fixed_grid:
            fps += self.fixed_grid.points()
        if self.paper:
            fps = default_fixed_points(robot) + fps
        return list(dict.fromkeys(fps))[:MAX_FIXED_POINTS + 1]  # one over the limit is enough to refuse

    def sampler(self) -> Sampler:
        """The initial conditions it asks for per fixed point: `random` states, else the grid (`levels` its
        explicit level values, else grid[0] of them evenly spaced, x grid[1] angles)."""
        return requested_sampler(grid=self.grid, levels=self.levels, random=self.random, seed=self.seed)


class TrainJobRequest(BaseModel):
    """Fit the policy to the table of the given optimisation jobs (default: every job of the model)."""

    model_config = ConfigDict(extra="forbid")

    robot: RobotName = ROBOT_FIELD
    job_ids: list[JsonId] = Field(default_factory=list, max_length=1000, description="optimisation jobs of the robot "
                                  "(default: every one of the robot's made with its model); another robot's is a 409")
    seed: Seed = 0
    epochs: Whole(ge=1, le=100_000) = Field(TrainConfig().epochs, description="Adam epochs: full-batch on a "
                                            "table of up to 5,000 rows, else at most this many of mini-batches "
                                            "(early stopping on held-out rows ends it sooner)")
    sample: Whole(ge=1) | None = Field(None, description="fit on a seeded sample of this many feasible rows "
                                       "(default: every feasible row)")
    cpus: Whole(ge=1, le=256) | None = Field(None, description="threads for the fit (default: the CPUs it may use); "
                                             "the fit is the same")
    ensemble: Whole(ge=1, le=20) = Field(TrainConfig().ensemble, description="networks averaged")
    verify_funnels: Flag = Field(True, description="queue a funnels job for the new policy (c* per fixed point)")
    funnel_samples: Whole(ge=300, le=100_000) = Field(DEFAULT_FUNNEL_SAMPLES,
                                                     description="states sampled per fixed point by that funnels job")
    funnel_method: Literal["hybrid", "reference"] = Field(DEFAULT_FUNNEL_METHOD, description="the path that funnels "
                                                          "job steps its states on: hybrid (the reference path only "
                                                          "where the fast path's error could change an outcome) or "
                                                          "reference (solve_ivp on every state, as before; the same c*)")


class FunnelsJobRequest(BaseModel):
    """Verify a policy's regions of attraction: c* per fixed point (workers/funnels.py)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={
        "description": "Verify a policy's regions of attraction: c* per fixed point. The job's simulated states "
                       "(fixed points x n) must fit this server's HOPPER_MAX_JOB_SOLVES, else 422 naming it; so "
                       "must the policy exist and hold a table (404 or 422)."})

    robot: RobotName = ROBOT_FIELD
    policy_id: JsonId | None = Field(None, description="default: the robot's latest valid policy; another robot's is "
                                                       "a 409")
    controller: OneStepLaw = Field("policy", description="the control law verified (named as POST /control's method "
                                   "and an execution's controller): policy, or online (Eqs. 5-7 solved per state)")
    fixed_points: list[tuple[Finite, Finite]] | None = Field(
        None, max_length=MAX_FIXED_POINTS, description="default: every fixed point of the policy's table")
    n: Whole(ge=300, le=100_000) = Field(DEFAULT_FUNNEL_SAMPLES, description="states sampled per fixed point")
    seed: Seed = 0
    c: Number(gt=0, le=16) | None = Field(
        None, description="the level sampled (default: the assumed c = 1; 4 for online)")


class JobsQuery(PageQuery):
    robot: RobotName | None = Field(None, description="only this robot's jobs (default: every robot's)")
    status: JobStatus | None = None
    kind: JobKind | None = None
