"""A soak: mixed load on the REST API for a long while, on Postgres, while jobs run and a runner is
restarted; nothing may fail, nothing may be lost, and no process may grow.

    .venv/bin/python -m bench.soak [--server postgresql://postgres@127.0.0.1:5432] [--minutes 30] [--clients 16]

What runs: a fresh database `hopper_bench_soak` with the paper table and its policy; a Ray head
(`ray start --head`, 2 CPUs, a token of its own); two `hopper runner`s joined to it; `hopper serve
--workers 2`. 16 clients on loopback, each in turn: seeded random plans in the box, pages of GET
/samples, short executions (5 trials, fast plant) of plans found. Every 60 s a small optimisation job
(2 fixed points x 105 initial conditions) is submitted; at half time one runner gets SIGTERM and a new
one starts. The resident memory of every server process (the supervisor, each uvicorn worker, each
runner) is read every 10 s.

Figures (issue 15): 0 errors; no plan or row lost (every plan answered is in the log, every job
completed with each of its rows once, `hopper db check` clean); each process's memory flat within
10 % after warm-up (the first 5 minutes).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench._common import free_port, fresh_database, machine, markdown_table, publish
from tests.helpers import wait_served

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
DB_NAME = "hopper_bench_soak"
WARM_UP_S = 300.0


def rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except OSError:
        return []


class Stack:
    def __init__(self, url: str):
        self.url = url
        self.folder = Path(tempfile.mkdtemp(prefix="hopper-soak-"))
        self.env = {k: v for k, v in os.environ.items() if k not in ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "RAY_ADDRESS")}
        self.env.update(RAY_AUTH_MODE="token", RAY_AUTH_TOKEN=secrets.token_hex(32), HOPPER_DATABASE_URL=url,
                        HOPPER_RUN_JOBS="false", HOPPER_PLAN_RATE_LIMIT="none", HOPPER_JOB_POLL_SECONDS="0.5",
                        HOPPER_PLAN_LOG_MAX="100000000",  # keep every plan: the soak counts them
                        HOPPER_CHECKPOINT_DIR=str(self.folder / "ck"))
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, argv: list[str]) -> None:
        self.procs[name] = subprocess.Popen(argv, env=self.env, start_new_session=True, stdout=subprocess.DEVNULL,
                                            stderr=open(self.folder / f"{name}.log", "a"))

    def stop(self, name: str) -> None:
        p = self.procs.pop(name)
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)

    def up(self) -> str:
        port = free_port()
        self.start("ray-head", [str(BIN / "ray"), "start", "--head", "--port", str(port), "--num-cpus", "2",
                                "--include-dashboard=false", "--disable-usage-stats", "--block",
                                "--temp-dir", str(self.folder / "ray")])
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # the address Ray itself picks (connect on UDP sends nothing)
            ip = s.getsockname()[0]
        self.ray_address = f"{ip}:{port}"
        deadline = time.time() + 60
        while time.time() < deadline:
            try:
                socket.create_connection((ip, port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.3)
        for name in ("runner-a", "runner-b"):
            self.start(name, [str(BIN / "hopper"), "runner", "--ray-address", self.ray_address])
        api_port = free_port()
        self.start("api", [str(BIN / "hopper"), "serve", "--port", str(api_port), "--workers", "2"])
        return f"http://127.0.0.1:{api_port}"

    def down(self) -> None:
        for name in ["api", "runner-a", "runner-b", "runner-a2", "ray-head"]:
            if name in self.procs:
                self.stop(name)
        Path("/tmp/ray/ray_current_cluster").unlink(missing_ok=True)

    def memory(self) -> dict[str, float]:
        out = {}
        api = self.procs.get("api")
        if api is not None:
            out["api supervisor"] = rss_mb(api.pid)
            # uvicorn's own supervisor (a child of ours when --workers > 1) and its worker processes
            for i, child in enumerate(sorted(c for c in children(api.pid))):
                out[f"api child {i}"] = rss_mb(child)
                for j, grandchild in enumerate(sorted(children(child))):
                    out[f"api worker {j}"] = rss_mb(grandchild)
        for name in ("runner-a", "runner-b", "runner-a2"):
            if name in self.procs:
                out[name] = rss_mb(self.procs[name].pid)
        return {k: v for k, v in out.items() if v is not None}


async def client(base: str, k: int, stop_at: float, out: dict, found: list) -> None:
    import httpx

    rng = np.random.default_rng([7, k])
    async with httpx.AsyncClient(base_url=base, timeout=60.0) as c:
        i = 0
        while time.perf_counter() < stop_at:
            i += 1
            if i % 3 == 0:
                kind, call = "GET /samples", c.get("/samples", params={"limit": 100, "offset": int(rng.integers(0, 700))})
            elif i % 5 == 0 and found:
                pid = found[int(rng.integers(len(found)))]
                kind = "POST /plans/{id}/executions"
                call = c.post(f"/plans/{pid}/executions", json={"trials": 5, "plant": "fast", "push_sigma": 0.2,
                                                               "seed": int(rng.integers(1 << 31))})
            else:
                kind = "POST /plan"
                body = {"start": [float(rng.uniform(0, 7)), float(rng.uniform(1.001, 2))],
                        "goal": [float(rng.uniform(0, 7)), float(rng.uniform(1.001, 2))],
                        "seed": int(rng.integers(1 << 31)), "planner": "rrt-robust"}
                call = c.post("/plan", json=body)
            rec = out.setdefault(kind, {"n": 0, "errors": 0, "lat": [], "codes": {}})
            t0 = time.perf_counter()
            try:
                r = await call
                ok = r.status_code in (200, 201)
                code = r.status_code
                if kind == "POST /plan" and ok:
                    body = r.json()
                    out["plan ids"].add(body["id"])
                    out["plan statuses"][body["status"]] = out["plan statuses"].get(body["status"], 0) + 1
                    if body["found"] and body["steps"]:
                        found.append(body["id"])
            except Exception as exc:  # counted, not raised
                ok, code = False, type(exc).__name__
            rec["n"] += 1
            rec["errors"] += not ok
            rec["lat"].append(time.perf_counter() - t0)
            rec["codes"][code] = rec["codes"].get(code, 0) + 1


async def jobs_and_restart(base: str, stack: Stack, stop_at: float, t0: float, minutes: float, jobs: list,
                           events: list) -> None:
    import httpx

    restarted = False
    fixed = [[2.0 + 0.5 * (i % 8), 1.3 + 0.05 * (i // 8 % 6)] for i in range(200)]
    n = 0
    async with httpx.AsyncClient(base_url=base, timeout=60.0) as c:
        next_job = time.perf_counter()
        while time.perf_counter() < stop_at:
            now = time.perf_counter()
            if now >= next_job:
                body = {"fixed_points": [fixed[2 * n % 200], fixed[(2 * n + 1) % 200]], "grid": [5, 21]}
                r = await c.post("/jobs/optimise", json=body)
                if r.status_code == 202:
                    jobs.append(r.json()["job_id"])
                else:
                    events.append(f"job submission answered {r.status_code}: {r.text[:200]}")
                n += 1
                next_job = now + 60.0
            if not restarted and now - t0 >= 30.0 * minutes:
                restarted = True
                events.append(f"{(now - t0) / 60:.1f} min: runner-a got SIGTERM; runner-a2 started")
                await asyncio.to_thread(stack.stop, "runner-a")
                stack.start("runner-a2", [str(BIN / "hopper"), "runner", "--ray-address", stack.ray_address])
            await asyncio.sleep(1.0)


async def memory_sampler(stack: Stack, stop_at: float, t0: float, samples: list) -> None:
    while time.perf_counter() < stop_at:
        samples.append((time.perf_counter() - t0, stack.memory()))
        await asyncio.sleep(10.0)


async def soak(base: str, stack: Stack, minutes: float, clients: int) -> dict:
    out: dict = {"plan ids": set(), "plan statuses": {}}
    found: list[int] = []
    jobs: list[int] = []
    events: list[str] = []
    samples: list = []
    t0 = time.perf_counter()
    stop_at = t0 + 60.0 * minutes
    await asyncio.gather(*(client(base, k, stop_at, out, found) for k in range(clients)),
                         jobs_and_restart(base, stack, stop_at, t0, minutes, jobs, events),
                         memory_sampler(stack, stop_at, t0, samples))
    return {"out": out, "jobs": jobs, "events": events, "memory": samples}


def wait_jobs(store, jobs: list[int], timeout: float = 900.0) -> list:
    deadline = time.time() + timeout
    while time.time() < deadline:
        recs = [store.jobs.require(j) for j in jobs]
        if all(r.status.finished for r in recs):
            return recs
        time.sleep(2.0)
    return [store.jobs.require(j) for j in jobs]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", default="postgresql://postgres@127.0.0.1:5432")
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--out", default=str(REPO / "docs" / "results" / "soak.md"))
    args = ap.parse_args()
    from db.store import Store

    url = fresh_database(args.server, DB_NAME, str(BIN / "hopper"))
    env = {**os.environ, "HOPPER_DATABASE_URL": url}
    print("the paper table and its policy ...", file=sys.stderr, flush=True)
    subprocess.run([str(BIN / "hopper"), "optimise", "--paper", "--json"], env=env, check=True, capture_output=True)
    ck = tempfile.mkdtemp(prefix="hopper-soak-ck-")
    subprocess.run([str(BIN / "hopper"), "train", "--no-funnels", "--checkpoint-dir", ck, "--json"], env=env, check=True,
                   capture_output=True)
    store = Store(url)
    stack = Stack(url)
    try:
        base = stack.up()
        wait_served(base, stack.procs["api"], timeout=120)
        print(f"soaking for {args.minutes} min ...", file=sys.stderr, flush=True)
        res = asyncio.run(soak(base, stack, args.minutes, args.clients))
        finished = wait_jobs(store, res["jobs"])
    finally:
        stack.down()
    out = res["out"]
    plan_ids = out.pop("plan ids")
    statuses = out.pop("plan statuses")
    from sqlalchemy import text as sql

    with store.engine.connect() as c:
        in_log = {int(i) for (i,) in c.execute(sql("SELECT id FROM plans"))}
    logged = len(in_log)
    missing = sorted(plan_ids - in_log)[:5]
    job_rows = [(j.id, j.status.value, j.n_total, store.samples.count(job_id=j.id)) for j in finished]
    lost_rows = [r for r in job_rows if r[1] != "completed" or r[2] != r[3]]
    check = subprocess.run([str(BIN / "hopper"), "db", "check", "--db", url], capture_output=True, text=True)

    rows = []
    for kind, rec in sorted(out.items()):
        lat = np.array(rec["lat"]) * 1000
        rows.append([kind, rec["n"], rec["errors"], f"{np.median(lat):.1f}", f"{np.percentile(lat, 99):.1f}",
                     ", ".join(f"{k}: {v}" for k, v in sorted(rec["codes"].items(), key=str))])
    mem_rows = []
    names = sorted({k for _, m in res["memory"] for k in m})
    flat_ok = True
    (REPO / "bench" / ".work").mkdir(parents=True, exist_ok=True)
    (REPO / "bench" / ".work" / "soak-memory.json").write_text(json.dumps(res["memory"]))
    for name in names:
        series = [(t, m[name]) for t, m in res["memory"] if name in m]
        # warm-up counted from the process's own first reading (a runner started at half time has its own)
        after = [v for t, v in series if t >= series[0][0] + WARM_UP_S] if series else []
        if len(after) < 2:
            mem_rows.append([name, f"{series[0][1]:.0f}" if series else "-", "-", "-", "- (not running long enough)"])
            continue
        growth = after[-1] / after[0] - 1
        spread = max(after) / min(after) - 1
        flat_ok &= spread <= 0.10
        mem_rows.append([name, f"{after[0]:.0f}", f"{after[-1]:.0f}", f"{max(after):.0f}",
                         f"{100 * growth:+.1f} % (max/min {100 * spread:.1f} %)"])
    errors = sum(r["errors"] for r in out.values())
    lines = [f"machine: {machine()}", "",
             f"## {args.minutes:g} minutes, {args.clients} clients on loopback, `hopper serve --workers 2` on Postgres, "
             "2 runners on a 2-CPU Ray head, one runner restarted at half time", "",
             markdown_table(["requests", "n", "errors", "p50 ms", "p99 ms", "status codes"], rows), "",
             f"plans answered {len(plan_ids)} ({', '.join(f'{k}: {v}' for k, v in sorted(statuses.items()))}), "
             f"in the log {logged}, answered but missing {len(missing)} {missing or ''}",
             f"optimisation jobs submitted {len(res['jobs'])}: "
             f"{sum(j[1] == 'completed' for j in job_rows)} completed with every row once, "
             f"{len(lost_rows)} not {lost_rows[:3] or ''}",
             f"`hopper db check`: {'clean' if check.returncode == 0 else 'FAILED'}",
             *[f"event: {e}" for e in res["events"]], "",
             f"### resident memory (MB) after the {WARM_UP_S / 60:.0f}-minute warm-up, read every 10 s", "",
             markdown_table(["process", "after warm-up", "at the end", "max", "change"], mem_rows), "",
             f"targets: errors {errors} (0): {'met' if errors == 0 else 'NOT met'}; plans and rows lost "
             f"{len(missing) + len(lost_rows)} (0): {'met' if not missing and not lost_rows else 'NOT met'}; "
             f"memory flat within 10 %: {'met' if flat_ok else 'NOT met'}"]
    if check.returncode:
        lines.append("```\n" + check.stdout[-3000:] + "\n```")
    publish("\n".join(lines) + "\n", args.out, "Soak")
    store.close()


if __name__ == "__main__":
    main()
