"""One repository per table, each over the store's one transaction helper (db.transaction.Transactor)."""

from db.repositories.benchmarks import BenchmarkRepository
from db.repositories.client_holds import ClientHoldRepository
from db.repositories.executions import ExecutionRepository
from db.repositories.fixed_points import FixedPointRepository
from db.repositories.funnels import FunnelRepository
from db.repositories.jobs import JobCounts, JobRepository
from db.repositories.plans import PlanRepository
from db.repositories.policies import PolicyRepository
from db.repositories.rate_counts import RateCountRepository
from db.repositories.robots import RobotCounts, RobotRepository
from db.repositories.samples import FixedPointSummary, SampleFilter, SampleRepository
from db.repositories.runners import RunnerRecord, RunnerRepository
from db.repositories.sessions import RevokedSessionRepository
from db.repositories.terrains import TerrainRepository

__all__ = ["BenchmarkRepository", "ClientHoldRepository", "ExecutionRepository", "FixedPointRepository", "FixedPointSummary", "FunnelRepository", "JobCounts", "JobRepository",
           "PlanRepository", "PolicyRepository", "RateCountRepository", "RevokedSessionRepository", "RobotCounts", "RobotRepository", "RunnerRecord", "RunnerRepository", "SampleFilter",
           "SampleRepository", "TerrainRepository"]
