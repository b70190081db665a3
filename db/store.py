"""The result store: one repository per table over one transaction helper, typed records out.

Every write that a Ray task's result causes is an upsert keyed by (job, fixed point, ic_index),
so a retried task never makes a duplicate row, and a write retried after a lost connection
(the server restarted) cannot either. Creating the store opens nothing: migrating is the
explicit step `migrate()`, and `require_migrated()` refuses a database that is behind.

    store.robots        RobotRepository        hoppers as data; every row below belongs to one (robot_id)
    store.terrains      TerrainRepository      the ground plans and executions ran on (terrain_id; NULL flat)
    store.jobs          JobRepository          (db/repositories/jobs.py)
    store.fixed_points  FixedPointRepository
    store.samples       SampleRepository       the optimisation table
    store.policies      PolicyRepository
    store.plans         PlanRepository
    store.executions    ExecutionRepository
    store.benchmarks    BenchmarkRepository
    store.funnels       FunnelRepository       verified regions of attraction
    store.rate_counts   RateCountRepository    rate limits, counted once for every API process
    store.revoked_sessions  RevokedSessionRepository  dashboard sessions logged out
    store.client_holds  ClientHoldRepository   the requests a client address holds, for every API process
    store.runners       RunnerRepository       the job runners that are up (a beat per poll)
"""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import func, select

from db import PAPER_ROBOT_ID
from db.errors import DatabaseUnavailable, NotMigrated
from db.models import Job
from db.notify import Listener
from db.repositories import (BenchmarkRepository, ClientHoldRepository, ExecutionRepository, FixedPointRepository, FixedPointSummary, FunnelRepository, JobCounts, JobRepository,
                             PlanRepository, PolicyRepository, RateCountRepository, RevokedSessionRepository, RobotCounts, RobotRepository, RunnerRepository, SampleFilter,
                             SampleRepository, TerrainRepository)
from db.repositories.samples import SAMPLE_ORDERS
from db.repositories.fixed_points import COORDINATE_TOLERANCE, params_key
from db.session import UNKNOWN, current_revision, files_head, head_revision, make_engine, stamped_revision, upgrade
from db.transaction import MAX_ID, Transactor
from db.url import DEFAULT_URL, normalise_url

__all__ = ["COORDINATE_TOLERANCE", "MAX_ID", "PAPER_ROBOT_ID", "SAMPLE_ORDERS", "FixedPointSummary", "JobCounts",
           "RobotCounts", "SampleFilter", "Store", "StoreStats", "params_key"]


@dataclass(frozen=True)
class StoreStats:
    url: str
    dialect: str
    revision: str | None
    jobs: int
    fixed_points: int
    samples: int
    feasible_samples: int
    policies: int
    plans: int
    executions: int
    jobs_by_status: dict[str, int]


class Store:
    def __init__(self, url: str | None = None, *, retry_seconds: float = 0.0):
        """A store on `url` (default sqlite:///hopper.db). Nothing is opened until the first query.

        retry_seconds: how long idempotent operations keep retrying a lost connection."""
        self.url = normalise_url(url or DEFAULT_URL)
        self.engine = make_engine(self.url)
        self.dialect = self.engine.dialect.name
        self.tx = Transactor(self.engine, self.url, retry_seconds=retry_seconds)
        self.robots = RobotRepository(self.tx)
        self.terrains = TerrainRepository(self.tx)
        self.jobs = JobRepository(self.tx)
        self.fixed_points = FixedPointRepository(self.tx)
        self.samples = SampleRepository(self.tx)
        self.policies = PolicyRepository(self.tx)
        self.plans = PlanRepository(self.tx)
        self.executions = ExecutionRepository(self.tx)
        self.benchmarks = BenchmarkRepository(self.tx)
        self.funnels = FunnelRepository(self.tx)
        self.rate_counts = RateCountRepository(self.tx)
        self.revoked_sessions = RevokedSessionRepository(self.tx)
        self.client_holds = ClientHoldRepository(self.tx)
        self.runners = RunnerRepository(self.tx)

    @property
    def safe_url(self) -> str:
        return self.tx.safe_url

    @property
    def retries(self) -> int:
        """Transient errors retried so far (a lost connection, a locked file)."""
        return self.tx.retries

    def close(self) -> None:
        self.engine.dispose()

    def listen(self, *channels: str) -> Listener:
        """A Listener on db.notify's channels (Postgres' LISTEN on a connection of its own; on SQLite its waits
        are plain sleeps): close it when done."""
        return Listener(self.engine, *channels)

    # ------------------------------------------------------------------ schema
    def migrate(self) -> str:
        """Apply the Alembic migrations (idempotent); returns the revision now current. A database already at
        the head (files_head) is left alone without loading Alembic (the embedded SQLite store is migrated
        by every command)."""
        try:
            head = files_head()
            if head is not None and stamped_revision(self.engine) == head:
                return head
            upgrade(self.engine)
            return current_revision(self.engine)
        except Exception as exc:
            raise DatabaseUnavailable(f"cannot migrate {self.tx.where}", self.tx.failure(exc)) from exc

    def revision(self) -> str | None:
        try:
            return current_revision(self.engine)
        except Exception as exc:
            raise DatabaseUnavailable(f"cannot open {self.tx.where}", self.tx.failure(exc)) from exc

    def require_migrated(self) -> str:
        """The head revision; NotMigrated (with the command to run) unless the schema is at it. The files' head
        and the stamp are read without Alembic (db.session.files_head, stamped_revision) where they are plain."""
        head = files_head()
        if head is None:
            head = head_revision(self.engine)
        try:
            stamped = stamped_revision(self.engine)
        except Exception as exc:
            raise DatabaseUnavailable(f"cannot open {self.tx.where}", self.tx.failure(exc)) from exc
        if stamped is UNKNOWN:
            stamped = self.revision()
        if stamped != head:
            raise NotMigrated(f"{self.tx.where} is not migrated: run `hopper db upgrade --db URL`", self.safe_url)
        return head

    # ------------------------------------------------------------------ counts
    def stats(self) -> StoreStats:
        by_status = self.tx.run(lambda s: {st: int(n) for st, n in
                                           s.execute(select(Job.status, func.count(Job.id)).group_by(Job.status))})
        return StoreStats(url=self.safe_url, dialect=self.dialect, revision=self.revision(), jobs=self.jobs.count(),
                          fixed_points=self.fixed_points.count(), samples=self.samples.count(),
                          feasible_samples=self.samples.count_feasible(), policies=self.policies.count(),
                          plans=self.plans.count(), executions=self.executions.count(), jobs_by_status=by_status)
