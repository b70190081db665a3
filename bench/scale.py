"""Cost as the work grows: whole-box optimisation tables into Postgres, a policy trained on the
largest, the planner on it beside the paper-table policy, and GET /samples on the large table.

    .venv/bin/python -m bench.scale [--server postgresql://postgres@127.0.0.1:5432] [--sizes 1k,27k,270k]

Each size is one `hopper optimise` process (the driver, with a private local Ray cluster of its
own) into a fresh database `hopper_bench_scale` on the server; the driver's peak memory is its
VmHWM, read from /proc while it runs. Fixed points on a grid over xdot in [1, 7], y in [1.2, 1.8]:

  1k    60 fixed points (10 x 6) x  18 initial conditions (3 levels x 6 angles)   = 1,080
  27k   60 fixed points (10 x 6) x 451 initial conditions (11 levels x 41 angles) = 27,060 (1 and 2 CPUs)
  270k 600 fixed points (100 x 6) x 451                                           = 270,600

Figures (issue 15): wall time within 1.25x of the rows' summed solver time / CPUs; 270k in <= 15 min;
2 CPUs >= 1.8x 1 CPU; per-solve cost flat within 20 %; driver peak <= 500 MB; the store's insert
rate; a policy trained on the largest table in <= 10 min and its plans on 1,000 seeded random
pairs beside the paper-table policy's; GET /samples by job and fixed point <= 20 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from bench._common import fresh_database, machine, markdown_table, publish, serving
from bench.scale_projection import marginal_driver_ms, projection

REPO = Path(__file__).resolve().parents[1]
HOPPER = str(Path(sys.executable).parent / "hopper")
DB_NAME = "hopper_bench_scale"
SIZES = {
    "1k": ("1:7:10,1.2:1.8:6", "3x6"),
    "9k": ("1:7:10,1.2:1.8:2", "11x41"),  # 20 x 451 = 9,020: per-solve and per-row costs in a few minutes
    "27k": ("1:7:10,1.2:1.8:6", "11x41"),
    "270k": ("1:7:100,1.2:1.8:6", "11x41"),
}


def peak_kib(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def cpu_seconds(pid: int) -> float | None:
    """The process's own CPU time so far (user + system), from /proc/PID/stat."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def run_hopper(args: list[str], url: str) -> dict:
    """One hopper command (a driver of its own) with its wall time, peak resident memory and CPU time
    (its own process: not its Ray workers')."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([HOPPER, *args, "--db", url, "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    peak, cpu = [0], [0.0]

    def watch():
        while proc.poll() is None:
            peak[0] = max(peak[0], peak_kib(proc.pid) or 0)
            cpu[0] = max(cpu[0], cpu_seconds(proc.pid) or 0.0)
            time.sleep(0.25)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    t.join()
    if proc.returncode:
        raise SystemExit(f"hopper {' '.join(args)} failed:\n{err[-3000:]}")
    return {"wall": wall, "peak_mb": peak[0] / 1024, "driver_cpu_s": cpu[0], "out": json.loads(out)}


def job_rows(store, job_id: int) -> dict:
    from sqlalchemy import text

    with store.engine.connect() as c:
        n, feasible, solve = c.execute(text("SELECT count(*), count(*) FILTER (WHERE feasible), sum(solve_time) "
                                            "FROM samples WHERE job_id = :j"), {"j": job_id}).one()
        workers = c.execute(text("SELECT count(DISTINCT worker) FROM samples WHERE job_id = :j"), {"j": job_id}).scalar()
    return {"rows": int(n), "feasible": int(feasible), "solve_s": float(solve), "workers": int(workers)}


def optimise(url: str, store, size: str, cpus: int) -> dict:
    fixed, grid = SIZES[size]
    r = run_hopper(["optimise", "--fixed-grid", fixed, "--grid", grid, "--workers", str(cpus)], url)
    job_id = r["out"]["job_id"]
    rows = job_rows(store, job_id)
    ideal = rows["solve_s"] / cpus
    return {"size": size, "cpus": cpus, "job_id": job_id, **rows, "wall": r["wall"], "ideal": ideal,
            "ratio": r["wall"] / ideal, "per_solve_ms": 1000 * r["wall"] * cpus / rows["rows"],
            "solver_ms": 1000 * rows["solve_s"] / rows["rows"], "peak_mb": r["peak_mb"],
            "driver_cpu_ms_per_row": 1000 * r["driver_cpu_s"] / rows["rows"]}


def insert_rate(store, job_id: int, n: int = 50_000, chunk: int = 35) -> tuple[float, float]:
    """Rows/s of the driver's own write path (upserts of chunk rows), rows copied from a stored job
    into a job of their own, and the writer's own CPU per row (ms): the rest of its time it waits on the
    database."""
    from db.records import JobKind

    src = store.samples.page(job_id=job_id, limit=n)
    tmp = store.jobs.create(kind=JobKind.OPTIMISE, parameters={"bench": "insert rate"}, n_total=len(src))
    by_fp: dict[int, list[dict]] = {}
    for r in src:
        by_fp.setdefault(r.fixed_point_id, []).append(r.__dict__)
    t0, c0 = time.perf_counter(), time.process_time()
    for fp, rows in by_fp.items():
        for i in range(0, len(rows), chunk):
            store.samples.upsert(job_id=tmp.id, fixed_point_id=fp, rows=rows[i:i + chunk])
    rate = len(src) / (time.perf_counter() - t0)
    cpu_ms = 1000 * (time.process_time() - c0) / len(src)
    store.jobs.delete(tmp.id, statuses=[store.jobs.require(tmp.id).status])
    return rate, cpu_ms


def plan_pairs(store, policy_id: int, n: int = 1000, seed: int = 0) -> dict:
    from service.planning.planners import PlannerConfig, build_planner
    from service.planning.termination import Termination
    from workers.policy import load_policy

    planner = build_planner(load_policy(store, policy_id), config=PlannerConfig(planner="rrt-goal"))
    rng = np.random.default_rng(seed)
    found, steps, ms = 0, [], []
    for i in range(n):
        start = (float(rng.uniform(0.0, 7.0)), float(rng.uniform(1.001, 2.0)))
        goal = (float(rng.uniform(0.0, 7.0)), float(rng.uniform(1.001, 2.0)))
        t0 = time.perf_counter()
        r = planner.plan(start, goal, seed=i, termination=Termination(max_nodes=1000, time_budget_ms=2000.0))
        ms.append(1000 * (time.perf_counter() - t0))
        if r.found:
            found += 1
            steps.append(len(r.steps))
    return {"found": found / n, "median_steps": float(np.median(steps)) if steps else None,
            "p95_steps": float(np.percentile(steps, 95)) if steps else None, "median_ms": statistics.median(ms)}


def samples_latency(url: str, store, job_id: int, n: int = 300) -> dict:
    import httpx

    fps = store.samples.job_summary(job_id=job_id)
    rng = np.random.default_rng(1)
    lat = []
    with serving(url, HOPPER) as base, httpx.Client(base_url=base) as c:
        for i in range(n + 30):
            fp = fps[int(rng.integers(len(fps)))]
            t0 = time.perf_counter()
            r = c.get("/samples", params={"job_id": job_id, "fixed_xdot": fp.xdot, "fixed_y": fp.y, "limit": 100})
            dt = 1000 * (time.perf_counter() - t0)
            assert r.status_code == 200 and r.json()["items"], r.text[:300]
            if i >= 30:
                lat.append(dt)
    return {"p50": float(np.median(lat)), "p99": float(np.percentile(lat, 99))}


def tables_section(runs: list[dict], rate: float, write_cpu_ms: float) -> list[str]:
    """The optimisation runs' table, the insert rate and the 10^6-solve projection from the largest run."""
    largest = max(runs, key=lambda r: (r["rows"], r["cpus"]))
    driver_row_ms = marginal_driver_ms(runs, largest) + max(1000 / rate - write_cpu_ms, 0.0)
    lines = [f"machine: {machine()}", "",
             f"## Whole-box tables into Postgres (`hopper optimise --fixed-grid ... --grid ...`, one driver)", "",
             markdown_table(
                 ["size", "Ray CPUs", "rows", "feasible", "wall s", "solver s / CPUs", "wall / ideal",
                  "wall x CPUs per row ms", "solver per row ms", "driver CPU per row ms", "driver peak MB",
                  "workers"],
                 [[r["size"], r["cpus"], f"{r['rows']:,}", f"{100 * r['feasible'] / r['rows']:.1f} %",
                   f"{r['wall']:.1f}", f"{r['ideal']:.1f}", f"{r['ratio']:.2f}", f"{r['per_solve_ms']:.2f}",
                   f"{r['solver_ms']:.2f}", f"{r['driver_cpu_ms_per_row']:.2f}" if "driver_cpu_ms_per_row" in r
                   else "-", f"{r['peak_mb']:.0f}", r["workers"]] for r in runs]), ""]
    one = next((r for r in runs if r["size"] == "27k" and r["cpus"] == 1), None)
    two = next((r for r in runs if r["size"] == "27k" and r["cpus"] == 2), None)
    if one and two:
        lines.append(f"27k with 2 CPUs / with 1: {one['wall'] / two['wall']:.2f}x (target >= 1.8x)")
    per = [r["per_solve_ms"] for r in runs if r["cpus"] == 2]
    lines += [f"per-solve cost (wall x CPUs / rows) over the 2-CPU runs: {min(per):.2f} to {max(per):.2f} ms "
              f"(spread {100 * (max(per) / min(per) - 1):.0f} %, target <= 20 %)",
              f"store insert rate (upserts of 35 rows, as the driver writes): {rate:,.0f} rows/s, the writer's own "
              f"CPU {write_cpu_ms:.3f} ms per row", "",
              *projection(largest["per_solve_ms"], driver_row_ms), ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", default="postgresql://postgres@127.0.0.1:5432")
    ap.add_argument("--sizes", default="1k,27k,270k")
    ap.add_argument("--out", default=str(REPO / "docs" / "results" / "scale.md"))
    ap.add_argument("--resume", action="store_true", help="keep the database and the runs recorded in "
                    "bench/.work/scale-runs.jsonl; run only what is missing (a run takes up to 11 min)")
    ap.add_argument("--tables-only", action="store_true", help="the optimisation runs, the insert rate and the "
                    "projection only, printed (no policies, plans or server; the page is not written)")
    args = ap.parse_args()
    from db.store import Store

    sizes = args.sizes.split(",")
    record = REPO / "bench" / ".work" / "scale-runs.jsonl"
    record.parent.mkdir(parents=True, exist_ok=True)
    if args.resume and record.exists():
        url = f"{args.server}/{DB_NAME}"
        done = [json.loads(line) for line in record.read_text().splitlines() if line.strip()]
    else:
        url, done = fresh_database(args.server, DB_NAME, HOPPER), []
        record.write_text("")
    store = Store(url)
    runs = []
    for size in sizes:
        for cpus in ([1, 2] if size == "27k" else [2]):
            was = next((r for r in done if (r["size"], r.get("cpus")) == (size, cpus)
                        and store.jobs.get(r["job_id"]) is not None), None)
            if was is not None:
                runs.append(was)
                continue
            print(f"optimising {size} on {cpus} CPU(s) ...", file=sys.stderr, flush=True)
            runs.append(optimise(url, store, size, cpus))
            with record.open("a") as f:
                f.write(json.dumps(runs[-1]) + "\n")
            print(json.dumps(runs[-1]), file=sys.stderr, flush=True)
    largest = max(runs, key=lambda r: (r["rows"], r["cpus"]))
    rate, write_cpu_ms = insert_rate(store, largest["job_id"])
    if args.tables_only:
        print("\n".join(tables_section(runs, rate, write_cpu_ms)))
        return store.close()

    trained = next((r for r in done if r.get("size") == "policies" and store.policies.get(r["scale table"])), None)
    if trained is None:
        print("training on the largest table, then on the paper's ...", file=sys.stderr, flush=True)
        ck = tempfile.mkdtemp(prefix="hopper-bench-scale-")
        t0 = time.perf_counter()
        big = run_hopper(["train", "--no-funnels", "--job", str(largest["job_id"]), "--checkpoint-dir", ck], url)
        train_s = time.perf_counter() - t0
        paper_job = run_hopper(["optimise", "--paper"], url)["out"]["job_id"]
        paper = run_hopper(["train", "--no-funnels", "--job", str(paper_job), "--checkpoint-dir", ck], url)
        trained = {"size": "policies", "scale table": big["out"]["policy_id"], "paper table": paper["out"]["policy_id"],
                   "train_s": train_s, "trained_rows": big["out"]["n_rows"], "peak_mb": big["peak_mb"]}
        with record.open("a") as f:
            f.write(json.dumps(trained) + "\n")
    train_s, trained_rows = trained["train_s"], trained["trained_rows"]
    policies = {name: trained[name] for name in ("scale table", "paper table")}
    plans = {name: plan_pairs(store, pid) for name, pid in policies.items()}
    lat = samples_latency(url, store, largest["job_id"])

    lines = tables_section(runs, rate, write_cpu_ms)
    lines += [f"## Policies and plans: 1,000 seeded random start/goal pairs in the box (rrt-goal, N_p = 1000, 2 s)", "",
              f"training on the {largest['rows']:,}-row table (`hopper train --no-funnels`, default config: fitted on "
              f"{trained_rows:,} rows, its feasible rows off the fixed points): {train_s:.0f} s (target <= 600 s), peak memory "
              f"{trained['peak_mb']:.0f} MB", "",
              markdown_table(["policy", "id", "found", "median steps", "p95 steps", "median ms per plan"],
                             [[name, policies[name], f"{100 * p['found']:.1f} %", p["median_steps"], p["p95_steps"],
                               f"{p['median_ms']:.1f}"] for name, p in plans.items()]), "",
              f"## GET /samples?job_id&fixed_xdot&fixed_y&limit=100 on the {largest['rows']:,}-row table "
              f"(`hopper serve`, 300 sequential requests after 30)", "",
              f"p50 {lat['p50']:.1f} ms, p99 {lat['p99']:.1f} ms (target <= 20 ms)"]
    publish("\n".join(lines) + "\n", args.out, "Scale")
    store.close()


if __name__ == "__main__":
    main()
