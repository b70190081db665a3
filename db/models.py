"""Tables of the result store (SQLAlchemy 2 typed ORM). The schema itself is made by the
Alembic migrations in db/migrations; tests check that the two agree."""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import (JSON, BigInteger, Boolean, DateTime, Float, ForeignKey, Index, Integer, LargeBinary, String, Text,
                        UniqueConstraint, true)
from sqlalchemy.orm import Mapped, mapped_column

from db import PAPER_ROBOT_ID
from db.model_base import Base, utcnow  # noqa: F401 (the repositories' clock, as before)


def robot_column(table: str) -> Mapped[int]:
    """A row's robot (migration 0012): every row stored before it is the paper's, and so is one
    written without a robot (the server default, as the migration filled it)."""
    return mapped_column(ForeignKey("robots.id", name=f"fk_{table}_robot_id"), index=True,
                         default=PAPER_ROBOT_ID, server_default=str(PAPER_ROBOT_ID))


class Robot(Base):
    """A hopper as data: its model (HopperParams), actuator limits, assumed ROA semi-axes and planning
    box (workers/model/robot.Robot is its validated form; db imports nothing of workers)."""

    __tablename__ = "robots"
    __table_args__ = (UniqueConstraint("name", name="uq_robots_name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(40))
    m: Mapped[float] = mapped_column(Float)  # kg
    g: Mapped[float] = mapped_column(Float)  # m/s^2
    l0: Mapped[float] = mapped_column(Float)  # m, leg length
    k: Mapped[float] = mapped_column(Float)  # N/m, leg spring
    eps: Mapped[float] = mapped_column(Float)  # smoothing of |x| in the energy integrand
    t_max: Mapped[float] = mapped_column(Float)  # s, the stance time limit
    theta_min: Mapped[float] = mapped_column(Float)  # rad, foot-angle bounds
    theta_max: Mapped[float] = mapped_column(Float)
    p_c_max: Mapped[float] = mapped_column(Float)  # N, the largest compression force
    p_r_max: Mapped[float] = mapped_column(Float)  # N, the largest restitution force
    s1: Mapped[float] = mapped_column(Float)  # m/s, ROA semi-axis in speed
    s2: Mapped[float] = mapped_column(Float)  # m, ROA semi-axis in apex height
    xdot_min: Mapped[float] = mapped_column(Float)  # the planning box (m/s, m)
    xdot_max: Mapped[float] = mapped_column(Float)
    y_min: Mapped[float] = mapped_column(Float)
    y_max: Mapped[float] = mapped_column(Float)
    description: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class Job(Base):
    """An optimisation or training job: its parameters, progress counters and outcome."""

    __tablename__ = "jobs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))  # a db.records.JobKind value
    status: Mapped[str] = mapped_column(String(16), default="queued")  # a db.records.JobStatus value
    parameters: Mapped[dict] = mapped_column(JSON)
    n_total: Mapped[int] = mapped_column(Integer, default=0)
    n_done: Mapped[int] = mapped_column(Integer, default=0)
    n_infeasible: Mapped[int] = mapped_column(Integer, default=0)  # rows done but not feasible
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    finished_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    updated_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow, onupdate=utcnow)
    error: Mapped[str | None] = mapped_column(Text)
    result: Mapped[dict | None] = mapped_column(JSON)  # summary written at the end (e.g. policy id)
    runner: Mapped[str | None] = mapped_column(String(128))  # the process driving it (host/pid)
    heartbeat_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))  # its driver's last sign of life
    provenance: Mapped[dict | None] = mapped_column(JSON)  # code version and machine it was submitted with
    robot_id: Mapped[int] = robot_column("jobs")


class FixedPoint(Base):
    """A limit cycle: apex fixed point, theta* and MCOT, for one set of model parameters, of one robot."""

    __tablename__ = "fixed_points"
    # a robot's own limit cycles: two robots of one model (other bounds, another box) do not share rows
    __table_args__ = (UniqueConstraint("robot_id", "xdot", "y", "params_key", name="uq_fixed_points_robot_state_params"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    xdot: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    theta_star: Mapped[float] = mapped_column(Float)
    cycle_mcot: Mapped[float] = mapped_column(Float)  # the limit cycle's cost of transport
    params_key: Mapped[str] = mapped_column(String(64))  # canonical JSON of the model parameters
    params: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    robot_id: Mapped[int] = robot_column("fixed_points")
    cycle_version: Mapped[str | None] = mapped_column(String(40), nullable=True)  # how theta* was found (0014)


class Sample(Base):
    """One initial condition x_k of one fixed point in one job, and its solved control u_k."""

    __tablename__ = "samples"
    __table_args__ = (UniqueConstraint("job_id", "fixed_point_id", "ic_index", name="uq_samples_job_fp_ic"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    fixed_point_id: Mapped[int] = mapped_column(ForeignKey("fixed_points.id"), index=True)
    ic_index: Mapped[int] = mapped_column(Integer)
    level: Mapped[float | None] = mapped_column(Float)
    angle_index: Mapped[int | None] = mapped_column(Integer)
    xdot: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    theta: Mapped[float] = mapped_column(Float)
    p_c: Mapped[float] = mapped_column(Float)
    p_r: Mapped[float] = mapped_column(Float)
    next_xdot: Mapped[float | None] = mapped_column(Float)
    next_y: Mapped[float | None] = mapped_column(Float)
    v_k: Mapped[float] = mapped_column(Float)
    v_next: Mapped[float | None] = mapped_column(Float)
    step_mcot: Mapped[float | None] = mapped_column(Float)  # the cost of this step from x_k under u_k
    feasible: Mapped[bool] = mapped_column(Boolean)
    status: Mapped[str] = mapped_column(String(32))
    message: Mapped[str] = mapped_column(Text)
    nit: Mapped[int] = mapped_column(Integer)
    nfev: Mapped[int] = mapped_column(Integer)
    solve_time: Mapped[float] = mapped_column(Float)
    worker: Mapped[str | None] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class Policy(Base):
    """A trained policy checkpoint, bytes included, so a service anywhere can load it from the database."""

    __tablename__ = "policies"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    train_job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))  # the training job
    trained_on: Mapped[list | None] = mapped_column(JSON)  # the optimisation jobs whose rows it was fitted to
    sha256: Mapped[str] = mapped_column(String(64))
    path: Mapped[str | None] = mapped_column(Text)
    n_rows: Mapped[int] = mapped_column(Integer)
    meta: Mapped[dict] = mapped_column(JSON)  # architecture, normalisation, training config, validation
    checkpoint: Mapped[bytes] = mapped_column(LargeBinary)
    valid: Mapped[bool] = mapped_column(Boolean, default=True)
    robot_id: Mapped[int] = robot_column("policies")


class Plan(Base):
    """A plan request and its answer, as the service returned it (the tree only when asked for)."""

    __tablename__ = "plans"
    __table_args__ = (Index("ix_plans_anonymous_id", "anonymous", "id"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    policy_id: Mapped[int | None] = mapped_column(ForeignKey("policies.id", ondelete="SET NULL"))
    found: Mapped[bool] = mapped_column(Boolean)
    status: Mapped[str] = mapped_column(String(32))
    n_steps: Mapped[int] = mapped_column(Integer)
    # what a listing shows, as columns: it reads neither JSON payload
    start_xdot: Mapped[float | None] = mapped_column(Float)
    start_y: Mapped[float | None] = mapped_column(Float)
    goal_xdot: Mapped[float | None] = mapped_column(Float)
    goal_y: Mapped[float | None] = mapped_column(Float)
    # a terrain plan's start X ([X, xdot, Y]) and goal_x (migration 0015; NULL on flat ground)
    start_x: Mapped[float | None] = mapped_column(Float)
    goal_x: Mapped[float | None] = mapped_column(Float)
    elapsed_ms: Mapped[float | None] = mapped_column(Float)  # its planning time, the result's (migration 0017)
    planner: Mapped[str | None] = mapped_column(String(32))
    anonymous: Mapped[bool] = mapped_column(Boolean, default=True, server_default=true())  # made without the token
    payload_bytes: Mapped[int] = mapped_column(Integer, default=0, server_default="0")  # request + result as stored
    request: Mapped[dict] = mapped_column(JSON, deferred=True)
    result: Mapped[dict] = mapped_column(JSON, deferred=True)
    robot_id: Mapped[int] = robot_column("plans")
    terrain_id: Mapped[int | None] = mapped_column(ForeignKey("terrains.id", name="fk_plans_terrain_id"), index=True)


class Execution(Base):
    """A Monte Carlo rollout of a stored plan on a plant: its parameters, summary and every trial."""

    __tablename__ = "executions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    plan_id: Mapped[int] = mapped_column(ForeignKey("plans.id", ondelete="CASCADE"), index=True)
    policy_id: Mapped[int | None] = mapped_column(ForeignKey("policies.id", ondelete="SET NULL"))
    controller: Mapped[str] = mapped_column(String(16))  # feedback | open-loop | replan
    n_trials: Mapped[int] = mapped_column(Integer)
    success_rate: Mapped[float] = mapped_column(Float)
    parameters: Mapped[dict] = mapped_column(JSON)  # plant, pushes, model error, hold, seed
    summary: Mapped[dict] = mapped_column(JSON)
    trials: Mapped[list] = mapped_column(JSON, deferred=True)  # per trial: success, steps, replans, states, pushes, controls, V
    # the execute job that stored it (None: run in a request): one execution per job (migration 0010)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL", name="fk_executions_job_id"))
    robot_id: Mapped[int] = robot_column("executions")
    terrain_id: Mapped[int | None] = mapped_column(ForeignKey("terrains.id", name="fk_executions_terrain_id"), index=True)

    __table_args__ = (UniqueConstraint("job_id", name="uq_executions_job_id"),)


class Benchmark(Base):
    """A planner comparison: planners x scenarios x seeds, each run a stored plan (OMPL's Planner Arena)."""

    __tablename__ = "benchmarks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    policy_id: Mapped[int | None] = mapped_column(ForeignKey("policies.id", ondelete="SET NULL"))
    parameters: Mapped[dict] = mapped_column(JSON)  # planners, scenarios, seeds, max_nodes, time budget
    n_runs: Mapped[int] = mapped_column(Integer, default=0)
    robot_id: Mapped[int] = robot_column("benchmarks")


class BenchmarkRun(Base):
    """One planner on one scenario with one seed: its outcome as columns (a box plot reads no JSON)."""

    __tablename__ = "benchmark_runs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    benchmark_id: Mapped[int] = mapped_column(ForeignKey("benchmarks.id", ondelete="CASCADE"), index=True)
    plan_id: Mapped[int | None] = mapped_column(ForeignKey("plans.id", ondelete="SET NULL"))
    planner: Mapped[str] = mapped_column(String(32))
    scenario: Mapped[str] = mapped_column(String(64))
    seed: Mapped[int] = mapped_column(Integer)
    status: Mapped[str] = mapped_column(String(32))
    found: Mapped[bool] = mapped_column(Boolean)
    n_steps: Mapped[int] = mapped_column(Integer)
    elapsed_ms: Mapped[float] = mapped_column(Float)
    tree_size: Mapped[int] = mapped_column(Integer)


class Funnel(Base):
    """A verified region of attraction: the largest level c* <= c of V(x; x_i) inside which a
    controller (the policy, or the online solve) meets the decay condition for at least `target` of
    the states with `confidence` (one-sided Clopper-Pearson), from `n` seeded samples simulated on
    the reference path."""

    __tablename__ = "funnels"
    __table_args__ = (UniqueConstraint("policy_id", "controller", "fixed_xdot", "fixed_y", name="uq_funnels_point"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    policy_id: Mapped[int] = mapped_column(ForeignKey("policies.id", ondelete="CASCADE"), index=True)
    job_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="SET NULL"))
    controller: Mapped[str] = mapped_column(String(16))  # "policy" or "online"
    fixed_xdot: Mapped[float] = mapped_column(Float)
    fixed_y: Mapped[float] = mapped_column(Float)
    c: Mapped[float] = mapped_column(Float)  # the level sampled
    c_star: Mapped[float] = mapped_column(Float)  # the verified level (0: none)
    n: Mapped[int] = mapped_column(Integer)  # states sampled in V <= c
    n_within: Mapped[int] = mapped_column(Integer)  # of them, inside V <= c_star
    n_met_within: Mapped[int] = mapped_column(Integer)  # of those, meeting the decay condition
    lower_bound: Mapped[float] = mapped_column(Float)  # Clopper-Pearson lower bound at c_star
    share_met: Mapped[float] = mapped_column(Float)  # share meeting the condition over all n
    share_strict: Mapped[float] = mapped_column(Float)  # share meeting Eq. 7 itself (no floor) over all n
    v_floor: Mapped[float] = mapped_column(Float)  # below it the condition is V_k+1 <= v_floor (workers/funnels.py)
    seed: Mapped[int] = mapped_column(Integer)
    alpha: Mapped[float] = mapped_column(Float)
    confidence: Mapped[float] = mapped_column(Float)
    target: Mapped[float] = mapped_column(Float)
    method: Mapped[str] = mapped_column(String(16))  # the propagator that simulated the step
    failures: Mapped[list] = mapped_column(JSON)  # [[xdot, y, v_k, v_next or null], ...] of the states that failed
    robot_id: Mapped[int] = robot_column("funnels")


class RateCount(Base):
    """Requests of one kind (a bucket) from one client address in one fixed window of a rate limit: the
    count every API worker process increments, so that a limit holds for the whole service."""

    __tablename__ = "rate_counts"

    bucket: Mapped[str] = mapped_column(String(32), primary_key=True)
    client: Mapped[str] = mapped_column(String(64), primary_key=True)
    window_start: Mapped[int] = mapped_column(BigInteger, primary_key=True)  # Unix seconds
    expires_at: Mapped[int] = mapped_column(BigInteger, index=True)  # no longer read after this (Unix seconds)
    count: Mapped[int] = mapped_column(Integer)


class RevokedSession(Base):
    """A dashboard session logged out before its maximum age: refused until it would have expired anyway."""

    __tablename__ = "revoked_sessions"

    sid: Mapped[str] = mapped_column(String(64), primary_key=True)
    expires_at: Mapped[int] = mapped_column(BigInteger, index=True)  # the session's own end (Unix seconds)


class ClientHold(Base):
    """One of the places a client address may hold at once (HOPPER_MAX_PER_CLIENT), taken by an API
    worker process for a request from its first header to its answer's last byte. The process renews
    its places' lease while it serves them; a crashed one's places expire with it."""

    __tablename__ = "client_holds"

    client: Mapped[str] = mapped_column(String(64), primary_key=True)
    slot: Mapped[int] = mapped_column(Integer, primary_key=True)  # 0 .. HOPPER_MAX_PER_CLIENT - 1
    holder: Mapped[str] = mapped_column(String(64), index=True)  # the process (host/pid/random)
    expires_at: Mapped[float] = mapped_column(Float, index=True)  # free after this unless renewed (Unix seconds)


from db.terrain_models import Terrain  # noqa: E402,F401 (plans.terrain_id, executions.terrain_id: NULL is flat)
from db.runner_models import Runner  # noqa: E402,F401 (live job runners, migration 0014)
