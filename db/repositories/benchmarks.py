"""The benchmarks and benchmark_runs tables: planner comparisons, one row per run."""

from __future__ import annotations

from sqlalchemy import func, select

from db import PAPER_ROBOT_ID
from db.models import Benchmark, BenchmarkRun
from db.records import BenchmarkRecord, BenchmarkRunRecord
from db.transaction import Repository

RUN_COLUMNS = ("plan_id", "planner", "scenario", "seed", "status", "found", "n_steps", "elapsed_ms", "tree_size")


class BenchmarkRepository(Repository):
    def add(self, *, parameters: dict, policy_id: int | None, runs: list[dict], robot_id: int = PAPER_ROBOT_ID) -> int:
        """A benchmark and all its runs, in one transaction (a half-stored comparison would mislead)."""
        def fn(s):
            b = Benchmark(parameters=parameters, policy_id=policy_id, n_runs=len(runs), robot_id=robot_id)
            s.add(b)
            s.flush()
            s.add_all([BenchmarkRun(benchmark_id=b.id, **{c: r[c] for c in RUN_COLUMNS}) for r in runs])
            return b.id

        return self.tx.run(fn, retry=False)

    def get(self, benchmark_id: int) -> BenchmarkRecord | None:
        return self._by_id(Benchmark, benchmark_id, BenchmarkRecord.from_orm)

    def list(self, *, limit: int = 100, offset: int = 0, robot_id: int | None = None) -> list[BenchmarkRecord]:
        q = select(Benchmark).order_by(Benchmark.id.desc()).limit(limit).offset(offset)
        if robot_id is not None:
            q = q.where(Benchmark.robot_id == robot_id)
        return self.tx.run(lambda s: [BenchmarkRecord.from_orm(b) for b in s.scalars(q)])

    def count(self, *, robot_id: int | None = None) -> int:
        q = select(func.count(Benchmark.id))
        if robot_id is not None:
            q = q.where(Benchmark.robot_id == robot_id)
        return self.tx.run(lambda s: int(s.scalar(q)))

    def runs(self, benchmark_id: int) -> list[BenchmarkRunRecord]:
        q = select(BenchmarkRun).where(BenchmarkRun.benchmark_id == benchmark_id).order_by(BenchmarkRun.id)
        return self.tx.run(lambda s: [BenchmarkRunRecord.from_orm(r) for r in s.scalars(q)])
