"""The dashboard's pages on a 100,000-row optimisation table (issue 16: every page of the table browser
answers in <= 200 ms): the whole HTML page as a browser gets it from `hopper serve`, sequential requests.

    .venv/bin/python -m bench.dashboard [--rows 100000] [--postgres postgresql://postgres@127.0.0.1:5432]

The table is made up (100 fixed points x 1000 initial conditions, about 10 % infeasible, costs drawn at
random): what is measured is paging, filtering and sorting, not the solver. Each page is fetched 9
times; the table shows the median and the slowest.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from bench._common import fresh_database, machine, markdown_table, serving

REPO = Path(__file__).resolve().parents[1]
HOPPER = str(REPO / ".venv" / "bin" / "hopper")


def fill(url: str, n_rows: int) -> tuple[int, int]:
    """One completed optimisation job of n_rows made-up rows over 100 fixed points; (job id, a fixed point id)."""
    import numpy as np

    from db.records import JobKind, JobStatus
    from db.store import Store

    rng = np.random.default_rng(0)
    store = Store(url)
    store.migrate()
    from workers.jobspec import OptimiseJobSpec

    per = n_rows // 100
    points = [(1.0 + 0.05 * k, 1.2 + 0.004 * k) for k in range(100)]
    spec = OptimiseJobSpec(fixed_points=points, sampler={"kind": "random", "n": per})
    job = store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=per * 100,
                            status=JobStatus.COMPLETED)
    t0, fp_ids = time.perf_counter(), []
    for xd, y in points:
        fp = store.fixed_points.upsert(xdot=xd, y=y, theta_star=0.2, cycle_mcot=0.5, params={"bench": 1})
        fp_ids.append(fp)
        feasible = rng.random(per) > 0.1
        levels = rng.choice([0.1, 0.25, 0.5, 0.75, 1.0], per)
        rows = [dict(ic_index=i, level=float(levels[i]), angle_index=i % 40, xdot=xd + rng.normal(0, 0.3),
                     y=y + rng.normal(0, 0.1), theta=float(rng.uniform(0, 0.5)), p_c=float(rng.uniform(0, 100)),
                     p_r=float(rng.uniform(0, 3000)), next_xdot=xd, next_y=y, v_k=float(levels[i]),
                     v_next=float(rng.uniform(0, 0.1)), step_mcot=float(rng.uniform(0.3, 1.2)) if feasible[i] else None,
                     feasible=bool(feasible[i]), status="solved" if feasible[i] else "infeasible", message="",
                     nit=10, nfev=20, solve_time=float(rng.uniform(0.001, 0.02))) for i in range(per)]
        store.samples.upsert(job_id=job.id, fixed_point_id=fp, rows=rows)
    print(f"filled {per * 100:,} rows in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    store.close()
    return job.id, fp_ids[50]


def pages(job: int, fp: int, n: int) -> list[tuple[str, str]]:
    last = (n // 100 - 1) * 100
    return [("table: first page", "/ui/table"), ("table: middle page", f"/ui/table?offset={n // 2}"),
            ("table: last page", f"/ui/table?offset={last}"),
            ("table: best rows (lowest MCOT), first page", "/ui/table?order=mcot&feasible=true"),
            ("table: best rows, middle page", f"/ui/table?order=mcot&feasible=true&offset={n // 2 - 10_000}"),
            ("table: failures only", "/ui/table?feasible=false"),
            ("table: failures only, last page", f"/ui/table?feasible=false&offset={int(n * 0.1) - 200}"),
            ("table: one job, slowest solves first", f"/ui/table?job_id={job}&order=-solve_time"),
            ("table: one fixed point, highest MCOT", f"/ui/table?fixed_point_id={fp}&order=-mcot"),
            ("table: one level", "/ui/table?level=0.5&offset=1000"),
            ("job page (summary of 100 fixed points, 1000-point scatter)", f"/ui/jobs/{job}?fixed_point_id={fp}"),
            ("jobs page", "/ui/jobs")]


def measure(base: str, job: int, fp: int, n: int) -> list[tuple]:
    import httpx

    rows = []
    with httpx.Client(base_url=base, timeout=60) as c:
        for name, path in pages(job, fp, n):
            c.get(path).raise_for_status()  # warm
            times = []
            for _ in range(9):
                t0 = time.perf_counter()
                r = c.get(path)
                times.append((time.perf_counter() - t0) * 1000)
                r.raise_for_status()
            rows.append((name, f"`{path}`", f"{statistics.median(times):.1f}", f"{max(times):.1f}",
                         f"{len(r.content) / 1024:.0f} KiB"))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rows", type=int, default=100_000)
    ap.add_argument("--postgres", help="also on a fresh database on this Postgres server")
    args = ap.parse_args()
    stores = []
    with tempfile.TemporaryDirectory() as tmp:
        stores.append(("SQLite", f"sqlite:///{tmp}/dashboard.db"))
        if args.postgres:
            stores.append(("Postgres", fresh_database(args.postgres, "hopper_bench_dashboard", HOPPER)))
        out = []
        for kind, url in stores:
            job, fp = fill(url, args.rows)
            with serving(url, HOPPER) as base:
                out += [(kind, *r) for r in measure(base, job, fp, args.rows)]
    print(f"machine: {machine()}\n")
    print(f"{args.rows:,} rows; each page fetched 9 times after one warm-up, sequentially (ms, the whole HTML page)\n")
    print(markdown_table(("store", "page", "path", "median ms", "slowest ms", "size"), out))


if __name__ == "__main__":
    main()
