"""The main job: trajectory optimisations fanned out on Ray, results written by the driver.

Tasks are pure (they compute and return); only the driver writes, with an idempotent upsert
keyed by (job, fixed point, ic_index), so a retried task never makes a duplicate and a
resumed job skips every stored row. Results are handled in the order they finish
(``ray.wait``), with a cap on what is in flight. The driver looks at the job's row between
results: a job cancelled there (`hopper jobs cancel`, POST /jobs/{id}/cancel) stops its tasks.
"""

from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Callable

import numpy as np

from db.records import JobKind
from db.store import FixedPointSummary, Store
from workers.jobs import Done, JobCancelled, JobFailed, Progress, RayDriver
from workers.jobspec import OptimiseJobSpec
from workers.model import LIMIT_CYCLE_VERSION, HopperParams
from workers.testhold import fixed_point_key, held_for_tests
from workers.trajopt import OptimiseSettings

if TYPE_CHECKING:
    from workers.model import LimitCycle

# The tasks' model code (the reference step, the solver: numba's kernels, scipy) is imported by the tasks that run
# it, in the Ray workers: the driver (a runner's actor) loads none of it (2.4-2.6 s of CPU per actor, on the
# cores the job's solves run on).


# --------------------------------------------------------------------------- tasks (pure)
def worker_name() -> str:
    try:
        import ray

        node = ray.get_runtime_context().get_node_id()[:12]
    except Exception:
        node = "local"
    return f"{socket.gethostname()}/{node}/{os.getpid()}"


@lru_cache(maxsize=256)
def _limit_cycle(xdot: float, y: float, params: HopperParams) -> "LimitCycle":
    from workers.model import find_limit_cycle

    return find_limit_cycle(xdot, y, params)


def known_cycles(store: Store, robot_id: int, fixed_points, params: dict) -> tuple[list[dict | None], dict]:
    """The cycles the store holds for these fixed points (the robot's, these parameters, this method), in their
    order (None: to compute), and their rows' ids: a stored theta* is the float find_limit_cycle returned."""
    stored = store.fixed_points.stored_cycles(fixed_points, params=params, robot_id=robot_id,
                                              cycle_version=LIMIT_CYCLE_VERSION)
    cycles, ids = [], {}
    for fp in fixed_points:
        row = stored.get((float(fp[0]), float(fp[1])))
        cycles.append(None if row is None else
                      {"fixed_point": tuple(fp), "theta_star": row.theta_star, "cycle_mcot": row.cycle_mcot})
        if row is not None:
            ids[tuple(fp)] = row.id
    return cycles, ids


def limit_cycle_task(fixed_point, params: dict) -> dict:
    """theta* of one fixed point, or the reason there is none."""
    from workers.model import NoLimitCycleError

    try:
        lc = _limit_cycle(float(fixed_point[0]), float(fixed_point[1]), HopperParams(**params))
    except NoLimitCycleError as exc:
        return {"fixed_point": tuple(fixed_point), "error": str(exc)}
    return {"fixed_point": tuple(fixed_point), "theta_star": lc.theta, "cycle_mcot": lc.mcot}


def solve_chunk(fixed_point, theta_star: float, settings: dict, ic_indices, states, ic_levels, angles) -> dict:
    """Solve a chunk of initial conditions of one fixed point; returns the rows, never writes."""
    from workers.trajopt import solve_initial_conditions

    held_for_tests(fixed_point_key(fixed_point))  # a test-only hook (workers/testhold.py)
    s = OptimiseSettings.from_dict(settings)
    rows = solve_initial_conditions(fixed_point, theta_star, np.asarray(states), s, ic_indices, ic_levels, angles)
    return {"fixed_point": tuple(fixed_point), "worker": worker_name(), "rows": [r.as_dict() for r in rows]}


# --------------------------------------------------------------------------- driver
@dataclass(frozen=True)
class OptimiseOutcome:
    job_id: int
    elapsed: float
    n_done: int
    n_infeasible: int
    fixed_points: list[FixedPointSummary]


class OptimiseDriver(RayDriver):
    """The optimisation job's driver: every missing row computed on Ray and stored (workers/jobs.py runs it:
    start, heartbeat, Ctrl-C, cancel, failure, finish). Stored rows stay whatever stops it."""

    kind = JobKind.OPTIMISE
    noun = "an optimisation"

    def __init__(self, store: Store, job_id: int, *, ray_address: str | None = None, num_cpus: int | None = None,
                 on_progress: Callable[[Progress], None] | None = None, max_in_flight: int | None = None,
                 poll_seconds: float = 1.0):
        super().__init__(store, job_id, ray_address=ray_address, num_cpus=num_cpus)
        self.on_progress, self.max_in_flight, self.poll_seconds = on_progress, max_in_flight, poll_seconds
        self.t0 = time.perf_counter()

    def decode(self, job) -> OptimiseJobSpec:
        return OptimiseJobSpec.from_dict(job.parameters)

    def start_fields(self) -> dict:
        return {"n_total": self.spec.n_total}

    def recount(self) -> None:
        self.store.jobs.refresh_counts(self.job_id)

    def work(self) -> Done:
        import ray

        store, job_id, spec, poll_seconds = self.store, self.job_id, self.spec, self.poll_seconds
        t0 = self.t0
        self.start_ray()
        remote_lc = ray.remote(max_retries=3)(limit_cycle_task)
        # SPREAD: chunks go round the nodes (the default packs short tasks onto the node the driver sits on)
        remote_chunk = ray.remote(max_retries=3, scheduling_strategy="SPREAD")(solve_chunk)
        counts = {"done": 0, "infeasible": 0}
        last = {"report": -1e9, "check": time.perf_counter()}

        def report(force: bool = False):
            # Counters are kept here and written at most every poll_seconds: a COUNT over the job's
            # rows after every chunk grows with the table (quadratic in its size); refresh_counts
            # recounts from the rows themselves at the start and the end.
            now = time.perf_counter()
            if not force and now - last["report"] < poll_seconds:
                return
            last["report"] = now
            store.jobs.update(job_id, n_done=counts["done"], n_infeasible=counts["infeasible"])
            if self.on_progress:
                self.on_progress(Progress(spec.n_total, counts["done"], counts["infeasible"], now - t0))

        params = spec.settings["params"]
        cycles, fp_ids = known_cycles(store, self.job.robot_id, spec.fixed_points, params)
        missing = [fp for fp, c in zip(spec.fixed_points, cycles) if c is None]
        found = iter(ray.get([remote_lc.remote(fp, params) for fp in missing]))
        cycles = [c if c is not None else next(found) for c in cycles]
        errors = [c["error"] for c in cycles if "error" in c]
        if errors:
            raise JobFailed("; ".join(errors))
        for c in cycles:
            if tuple(c["fixed_point"]) not in fp_ids:
                fp_ids[tuple(c["fixed_point"])] = store.fixed_points.upsert(
                    xdot=c["fixed_point"][0], y=c["fixed_point"][1], theta_star=c["theta_star"],
                    cycle_mcot=c["cycle_mcot"], params=params, robot_id=self.job.robot_id,  # the job's robot's cycles
                    cycle_version=LIMIT_CYCLE_VERSION)
        done = store.samples.done_keys(job_id=job_id)
        settings_ref = ray.put(spec.settings)

        def chunks():
            # generated a fixed point at a time as the queue drains: never the whole job's work at once
            for c in cycles:
                fp = tuple(c["fixed_point"])
                ic = spec.initial_conditions(fp)
                todo = [i for i in range(len(ic)) if (fp_ids[fp], i) not in done]
                for start in range(0, len(todo), spec.chunk_size):
                    idx = todo[start:start + spec.chunk_size]
                    yield fp, c["theta_star"], idx, ic.states[idx], ic.ic_level[idx], ic.angle_index[idx]

        cap = self.max_in_flight or 4 * int(ray.available_resources().get("CPU", 2) or 2)
        counts["done"], counts["infeasible"] = store.jobs.refresh_counts(job_id)
        report(force=True)
        work = chunks()
        more = True
        while more or self.pending:
            while more and len(self.pending) < cap:
                item = next(work, None)
                if item is None:
                    more = False
                    break
                fp, th, idx, st, lv, an = item
                self.pending.append(remote_chunk.remote(fp, th, settings_ref, idx, st, lv, an))
            ready, self.pending = ray.wait(self.pending, num_returns=1, timeout=poll_seconds)
            if ready and self.pending:  # whatever else has finished too: written in the same round
                more_ready, self.pending = ray.wait(self.pending, num_returns=len(self.pending), timeout=0)
                ready += more_ready
            by_fp: dict[int, list[dict]] = {}
            for out in ray.get(ready):
                rows = by_fp.setdefault(fp_ids[tuple(out["fixed_point"])], [])
                for r in out["rows"]:
                    r["worker"] = out["worker"]
                    rows.append(r)
            # One transaction per round, whatever finished; it retries a lost connection
            # (store.retry_seconds): the rows are in memory till then.
            counts["done"] += store.samples.upsert_many(job_id=job_id, rows_by_fixed_point=by_fp)
            counts["infeasible"] += sum(not r["feasible"] for rows in by_fp.values() for r in rows)
            report()
            if time.perf_counter() - last["check"] >= poll_seconds or not (more or self.pending):
                last["check"] = time.perf_counter()
                if self.cancelled():
                    raise JobCancelled(f"job {job_id} was cancelled; its rows are kept (resume it to finish)")
        report(force=True)
        elapsed = time.perf_counter() - t0
        n_done, n_infeasible = store.jobs.refresh_counts(job_id)
        outcome = OptimiseOutcome(job_id=job_id, elapsed=elapsed, n_done=n_done, n_infeasible=n_infeasible,
                                  fixed_points=store.samples.job_summary(job_id=job_id))
        return Done(outcome, {"elapsed": elapsed, "n_done": n_done, "n_infeasible": n_infeasible,
                              "stored_cycles": len(spec.fixed_points) - len(missing)})


def run_optimise_job(store: Store, job_id: int, **options) -> OptimiseOutcome:
    """Run (or resume) the optimisation job: every missing row is computed and stored (OptimiseDriver's
    options). KeyboardInterrupt marks the job cancelled and re-raises; a cancellation seen in the job's
    row raises JobCancelled. Stored rows stay in both cases."""
    return OptimiseDriver(store, job_id, **options).run()
