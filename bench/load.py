"""Load on the REST API: concurrent clients on loopback for a while, seeded random plan requests in the
planning box and pages of GET /samples.

    .venv/bin/python -m bench.load [--db URL] [--clients 32] [--seconds 30] [--seed 0]

`hopper serve --workers N` runs in a subprocess, once with 1 and once with 2 uvicorn workers (on the
embedded SQLite file; without --db the paper table is built and a policy trained first); the clients
are asyncio tasks with one keep-alive connection each. Targets: 0 errors, 0 requests over the time
budget (issue 9); with 2 workers >= 1.6x the throughput of 1 and p99 <= 250 ms (issue 15).
"""

from __future__ import annotations

import argparse
import asyncio
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench._common import machine, markdown_table, serving

HOPPER = str(Path(sys.executable).parent / "hopper")


def build_store() -> str:
    tmp = Path(tempfile.mkdtemp(prefix="hopper-bench-load-"))
    url = f"sqlite:///{tmp / 'load.db'}"
    subprocess.run([HOPPER, "optimise", "--paper", "--db", url, "--json"], check=True, capture_output=True)
    subprocess.run([HOPPER, "train", "--no-funnels", "--db", url, "--checkpoint-dir", str(tmp / "ck"), "--json"],
                   check=True, capture_output=True)
    return url


async def client(base: str, k: int, stop_at: float, seed: int, out: dict) -> None:
    import httpx

    rng = np.random.default_rng([seed, k])
    async with httpx.AsyncClient(base_url=base, timeout=30.0) as c:
        i = 0
        while time.perf_counter() < stop_at:
            i += 1
            if i % 4 == 0:
                kind = "GET /samples"
                call = c.get("/samples", params={"limit": 100, "offset": int(rng.integers(0, 700))})
            else:
                kind = "POST /plan"
                body = {"start": [float(rng.uniform(0, 7)), float(rng.uniform(1.001, 2))],
                        "goal": [float(rng.uniform(0, 7)), float(rng.uniform(1.001, 2))], "seed": int(rng.integers(1 << 31))}
                call = c.post("/plan", json=body)
            t0 = time.perf_counter()
            try:
                r = await call
                ok = r.status_code == 200
                status = r.json().get("status") if kind == "POST /plan" and ok else None
            except Exception as exc:  # counted, not raised
                ok, status, r = False, repr(exc), None
            dt = time.perf_counter() - t0
            rec = out.setdefault(kind, {"lat": [], "errors": 0, "statuses": {}, "codes": {}})
            rec["lat"].append(dt)
            rec["errors"] += not ok
            code = r.status_code if r is not None else "exception"
            rec["codes"][code] = rec["codes"].get(code, 0) + 1
            if status:
                rec["statuses"][status] = rec["statuses"].get(status, 0) + 1


async def run_load(base: str, clients: int, seconds: float, seed: int) -> dict:
    out: dict = {}
    stop_at = time.perf_counter() + seconds
    await asyncio.gather(*(client(base, k, stop_at, seed, out) for k in range(clients)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", help="a store with a trained policy (default: build one)")
    ap.add_argument("--clients", type=int, default=32)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", default="1,2", help="uvicorn worker counts to run, one after the other")
    args = ap.parse_args()
    url = args.db or build_store()
    budget_ms = 2000.0  # the default HOPPER_PLAN_TIME_BUDGET_MS
    print(f"machine: {machine()}\n")
    print(f"## {args.clients} concurrent clients for {args.seconds:g} s on loopback (`hopper serve --workers N`, "
          f"SQLite), plan time budget {budget_ms:g} ms\n")
    rows, throughput, p99 = [], {}, {}
    total_errors = total_over = 0
    for workers in (int(w) for w in args.workers.split(",")):
        with serving(url, HOPPER, workers=workers) as base:
            asyncio.run(run_load(base, 4, 3.0, args.seed + 1))  # warm-up (each worker compiles and loads)
            out = asyncio.run(run_load(base, args.clients, args.seconds, args.seed))
        throughput[workers] = sum(len(r["lat"]) for r in out.values()) / args.seconds
        p99[workers] = float(np.percentile(np.concatenate([r["lat"] for r in out.values()]) * 1e3, 99))
        for kind in ("POST /plan", "GET /samples"):
            rec = out.get(kind, {"lat": [0.0], "errors": 0, "statuses": {}, "codes": {}})
            lat = np.array(rec["lat"]) * 1e3
            over = int(np.sum(lat > budget_ms))
            total_errors += rec["errors"]
            total_over += over
            rows.append((workers, kind, len(lat), f"{len(lat) / args.seconds:.0f}", rec["errors"], over,
                         f"{np.percentile(lat, 50):.1f}", f"{np.percentile(lat, 99):.1f}", f"{lat.max():.1f}",
                         ", ".join(f"{k}: {v}" for k, v in sorted(rec["statuses"].items())) or "-"))
    print(markdown_table(("workers", "requests", "n", "per s", "errors", f"over {budget_ms:g} ms", "p50 ms", "p99 ms",
                          "max ms", "plan statuses"), rows))
    print(f"\ntargets: errors {total_errors} (target 0): {'met' if total_errors == 0 else 'NOT met'}; "
          f"requests over the time budget {total_over} (target 0): {'met' if total_over == 0 else 'NOT met'}")
    if 1 in throughput and 2 in throughput:
        ratio = throughput[2] / throughput[1]
        print(f"throughput with 2 workers / with 1: {ratio:.2f}x (target >= 1.6x): "
              f"{'met' if ratio >= 1.6 else 'NOT met'}; p99 with 2 workers {p99[2]:.0f} ms (target <= 250 ms): "
              f"{'met' if p99[2] <= 250 else 'NOT met'}")


if __name__ == "__main__":
    main()
