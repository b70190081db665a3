"""The main job: trajectory optimisations fanned out on Ray, results written by the driver.

Tasks are pure (they compute and return); only the driver writes, with an idempotent upsert
keyed by (job, fixed point, ic_index), so a retried task never makes a duplicate and a
resumed job skips every stored row. Results are handled in the order they finish
(``ray.wait``), with a cap on what is in flight.
"""

from __future__ import annotations

import math
import os
import socket
import time
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Callable

import numpy as np

from db.store import Store
from workers.model import HopperParams, LimitCycle, NoLimitCycleError, find_limit_cycle
from workers.trajopt import OptimiseSettings, solve_initial_conditions


@dataclass
class OptimiseJobSpec:
    """What an optimisation job computes; stored as the job's parameters."""

    fixed_points: list[tuple[float, float]]
    sampler: dict = field(default_factory=lambda: {"kind": "grid", "levels": 5, "angles": 21})
    settings: dict = field(default_factory=lambda: OptimiseSettings().as_dict())
    chunk_size: int = 35

    def __post_init__(self) -> None:
        self.fixed_points = [(float(a), float(b)) for a, b in self.fixed_points]
        if not self.fixed_points:
            raise ValueError("an optimisation job needs at least one fixed point")
        for xd, y in self.fixed_points:
            if not (math.isfinite(xd) and math.isfinite(y)):
                raise ValueError(f"fixed point ({xd}, {y}) is not finite")
        kind = self.sampler.get("kind")
        if kind == "grid":
            levels = self.sampler.get("levels", 0)
            if isinstance(levels, (list, tuple)):
                c = self.optimise_settings.lyapunov.c
                if not levels or any(not (0.0 <= float(v) <= c) for v in levels):
                    raise ValueError(f"grid levels must lie in [0, c = {c}], got {levels}")
            elif int(levels) < 1:
                raise ValueError("a grid needs levels >= 1 and angles >= 1")
            if int(self.sampler.get("angles", 0)) < 1:
                raise ValueError("a grid needs levels >= 1 and angles >= 1")
        elif kind == "random":
            if int(self.sampler.get("n", 0)) < 1:
                raise ValueError("random sampling needs n >= 1")
        else:
            raise ValueError(f"unknown sampler {kind!r} (grid or random)")
        OptimiseSettings.from_dict(self.settings)  # validates alpha, bounds, model parameters

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "OptimiseJobSpec":
        return cls(fixed_points=[tuple(p) for p in d["fixed_points"]], sampler=dict(d["sampler"]),
                   settings=dict(d["settings"]), chunk_size=int(d.get("chunk_size", 35)))

    @property
    def optimise_settings(self) -> OptimiseSettings:
        return OptimiseSettings.from_dict(self.settings)

    def initial_conditions(self, fixed_point):
        lyap = self.optimise_settings.lyapunov
        if self.sampler["kind"] == "grid":
            levels = self.sampler["levels"]
            return lyap.grid(fixed_point, list(levels) if isinstance(levels, (list, tuple)) else int(levels),
                             int(self.sampler["angles"]))
        # One stream per fixed point, from the job's seed and the point's place in the job,
        # so that a resumed job draws the very same samples.
        index = self.fixed_points.index(tuple(fixed_point))
        return lyap.random(fixed_point, int(self.sampler["n"]), seed=[int(self.sampler.get("seed", 0)), index])

    def n_per_fixed_point(self) -> int:
        s = self.sampler
        if s["kind"] == "grid":
            n_levels = len(s["levels"]) if isinstance(s["levels"], (list, tuple)) else int(s["levels"])
            return n_levels * int(s["angles"])
        return int(s["n"])

    @property
    def n_total(self) -> int:
        return len(self.fixed_points) * self.n_per_fixed_point()


def build_optimise_spec(*, paper: bool = False, fixed_points=(), grid: tuple[int, int] = (5, 21), levels=None,
                        random: int | None = None, seed: int = 0, alpha: float = 0.9, max_force: float = 10000.0,
                        chunk_size: int = 35) -> OptimiseJobSpec:
    """The job a user asks for with `hopper optimise` or POST /jobs/optimise (ValueError if malformed)."""
    from workers.model import OrbitalLyapunov
    from workers.reference_data import PAPER_FIXED_POINTS
    from workers.trajopt import Bounds

    fps = [tuple(map(float, p)) for p in fixed_points]
    if paper:
        fps = list(PAPER_FIXED_POINTS) + fps
    if not fps:
        raise ValueError("give the paper's fixed points or at least one fixed point")
    if random is not None:
        sampler = {"kind": "random", "n": int(random), "seed": int(seed)}
    else:
        sampler = {"kind": "grid", "levels": list(map(float, levels)) if levels else int(grid[0]), "angles": int(grid[1])}
    if chunk_size < 1:
        raise ValueError("chunk_size must be >= 1")
    settings = OptimiseSettings(lyapunov=OrbitalLyapunov(alpha=alpha), bounds=Bounds(p_c=(0.0, max_force), p_r=(0.0, max_force)))
    return OptimiseJobSpec(fixed_points=list(dict.fromkeys(fps)), sampler=sampler, settings=settings.as_dict(),
                           chunk_size=chunk_size)


# --------------------------------------------------------------------------- tasks (pure)
def worker_name() -> str:
    try:
        import ray

        node = ray.get_runtime_context().get_node_id()[:12]
    except Exception:
        node = "local"
    return f"{socket.gethostname()}/{node}/{os.getpid()}"


@lru_cache(maxsize=256)
def _limit_cycle(xdot: float, y: float, params: HopperParams) -> LimitCycle:
    return find_limit_cycle(xdot, y, params)


def limit_cycle_task(fixed_point, params: dict) -> dict:
    """theta* of one fixed point, or the reason there is none."""
    try:
        lc = _limit_cycle(float(fixed_point[0]), float(fixed_point[1]), HopperParams(**params))
    except NoLimitCycleError as exc:
        return {"fixed_point": tuple(fixed_point), "error": str(exc)}
    return {"fixed_point": tuple(fixed_point), "theta_star": lc.theta, "mcot": lc.mcot}


def solve_chunk(fixed_point, theta_star: float, settings: dict, ic_indices, states, levels, angles) -> dict:
    """Solve a chunk of initial conditions of one fixed point; returns the rows, never writes."""
    s = OptimiseSettings.from_dict(settings)
    rows = solve_initial_conditions(fixed_point, theta_star, np.asarray(states), s, ic_indices, levels, angles)
    return {"fixed_point": tuple(fixed_point), "worker": worker_name(), "rows": [r.as_dict() for r in rows]}


# --------------------------------------------------------------------------- driver
def ensure_ray(address: str | None = None, num_cpus: int | None = None) -> None:
    """Join a cluster (address or RAY_ADDRESS) or start a local one with num_cpus CPUs."""
    import logging

    import ray

    if ray.is_initialized():
        return
    address = address or os.environ.get("RAY_ADDRESS") or None
    common = dict(include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
    if address:
        ray.init(address=address, **common)
    else:
        ray.init(num_cpus=num_cpus or os.cpu_count(), **common)


@dataclass
class Progress:
    n_total: int
    n_done: int
    n_failed: int
    elapsed: float


class JobFailed(RuntimeError):
    pass


def run_optimise_job(store: Store, job_id: int, *, ray_address: str | None = None, num_cpus: int | None = None,
                     on_progress: Callable[[Progress], None] | None = None, max_in_flight: int | None = None) -> dict:
    """Run (or resume) the optimisation job: every missing row is computed and stored.

    KeyboardInterrupt marks the job cancelled and re-raises; stored rows stay."""
    import ray

    job = store.require_job(job_id)
    if job["kind"] != "optimise":
        raise JobFailed(f"job {job_id} is a {job['kind']} job, not an optimisation")
    spec = OptimiseJobSpec.from_dict(job["parameters"])
    t0 = time.perf_counter()
    store.update_job(job_id, status="running", error=None, n_total=spec.n_total)
    ensure_ray(ray_address, num_cpus)
    remote_lc = ray.remote(max_retries=3)(limit_cycle_task)
    remote_chunk = ray.remote(max_retries=3)(solve_chunk)
    pending = []
    try:
        params = spec.settings["params"]
        cycles = ray.get([remote_lc.remote(fp, params) for fp in spec.fixed_points])
        errors = [c["error"] for c in cycles if "error" in c]
        if errors:
            raise JobFailed("; ".join(errors))
        fp_ids = {}
        for c in cycles:
            fp_ids[tuple(c["fixed_point"])] = store.upsert_fixed_point(
                xdot=c["fixed_point"][0], y=c["fixed_point"][1], theta_star=c["theta_star"], mcot=c["mcot"],
                params=params)
        done = store.done_keys(job_id=job_id)
        settings_ref = ray.put(spec.settings)
        work = []
        for c in cycles:
            fp = tuple(c["fixed_point"])
            ic = spec.initial_conditions(fp)
            todo = [i for i in range(len(ic)) if (fp_ids[fp], i) not in done]
            for start in range(0, len(todo), spec.chunk_size):
                idx = todo[start:start + spec.chunk_size]
                work.append((fp, c["theta_star"], idx, ic.states[idx], ic.level[idx], ic.angle_index[idx]))
        cap = max_in_flight or 4 * int(ray.available_resources().get("CPU", 2) or 2)
        n_done, n_failed = store.refresh_job_counts(job_id)
        if on_progress:
            on_progress(Progress(spec.n_total, n_done, n_failed, time.perf_counter() - t0))
        queue = list(reversed(work))
        while queue or pending:
            while queue and len(pending) < cap:
                fp, th, idx, st, lv, an = queue.pop()
                pending.append(remote_chunk.remote(fp, th, settings_ref, idx, st, lv, an))
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                out = ray.get(ref)
                rows = [{**r, "worker": out["worker"]} for r in out["rows"]]
                store.upsert_samples(job_id=job_id, fixed_point_id=fp_ids[tuple(out["fixed_point"])], rows=rows)
            n_done, n_failed = store.refresh_job_counts(job_id)
            if on_progress:
                on_progress(Progress(spec.n_total, n_done, n_failed, time.perf_counter() - t0))
    except KeyboardInterrupt:
        for ref in pending:
            ray.cancel(ref, force=True)
        store.refresh_job_counts(job_id)
        store.update_job(job_id, status="cancelled", error="interrupted (Ctrl-C); resume with --resume")
        raise
    except JobFailed as exc:
        store.update_job(job_id, status="failed", error=str(exc))
        raise
    except Exception as exc:
        store.update_job(job_id, status="failed", error=f"{exc.__class__.__name__}: {exc}")
        raise
    elapsed = time.perf_counter() - t0
    summary = {"job_id": job_id, "elapsed": elapsed, "fixed_points": store.job_summary(job_id=job_id)}
    n_done, n_failed = store.refresh_job_counts(job_id)
    store.update_job(job_id, status="completed", result={"elapsed": elapsed, "n_done": n_done, "n_infeasible": n_failed})
    return summary
