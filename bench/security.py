"""Benchmark of the attacks of issue 28, before (a copy of main's tree, --before DIR) and after (this tree).

    git archive "$(git rev-parse ":/Merge branch .issue-28.")^1" | tar -x -C /tmp/main28      # main's tree, for "before"
    .venv/bin/python -m bench.security --before /tmp/main28 [--db URL] [--seconds 30]

Load: 2 cores shared with other work; quote the ratios.

1. The JSON-depth guard on the attack body (an unterminated string of escaped quotes): main's expression
   timed on 2, 4 and 8 KiB (quadratic: a 1 MiB body is extrapolated from their fit, not run), this
   tree's json_depth on 1 MiB (median of 5).
2. 32 stalled request bodies (headers and 7 bytes of a 1000-byte body, then nothing) held against a
   server, then 30 sequential GET /plans: their statuses and median latency, and when the stalled ones
   were answered.
3. The slot share of a token holder under anonymous load: 6 anonymous clients (other addresses, through
   a trusted proxy header) ask for 10-second plans in a loop, while the token holder asks for the
   paper's first scenario (2 s budget) and a robot for /control, for --seconds.

Servers: uvicorn in a subprocess on 127.0.0.1 with the tree on PYTHONPATH (loopback only), one worker,
HOPPER_PLAN_CONCURRENCY=2, the rate limit off (the load is the worst case it would allow), X-Forwarded-For
believed from 127.0.0.1 (the anonymous clients' addresses). Without --db it builds the paper table and
trains the test suite's quick policy (tests/service/api/conftest.py) in a temporary folder.
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from bench._common import free_port, machine, markdown_table, median_time
from tests.helpers import served

REPO = Path(__file__).resolve().parents[1]
HOPPER = str(Path(sys.executable).parent / "hopper")
TOKEN = "bench-security-Zq8Lr3Vx9Kp2Mw7Ny4Tb"
#: main's string pattern (before the security pass) of the JSON-depth guard, for "before"
MAIN_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')
HARD = {"start": [2.0, 1.3], "goal": [6.5, 1.9], "max_nodes": 10_000, "time_budget_ms": 10_000, "planner": "rrt"}
PAPER = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "time_budget_ms": 2000}
CONTROL = {"state": [3.2, 1.35], "fixed_point": [3.5, 1.3]}


def attack_body(n: int) -> bytes:
    return b'"' + b'\\"' * ((n - 1) // 2)


def freeze_times() -> list[tuple]:
    from service.api.body_limits import json_depth

    sizes = [2 << 10, 4 << 10, 8 << 10]
    before = []
    for n in sizes:
        t0 = time.perf_counter()
        MAIN_JSON_STRING.sub(b"", attack_body(n))
        before.append(time.perf_counter() - t0)
    k, logc = np.polyfit(np.log(sizes), np.log(before), 1)
    mib = 1 << 20
    extrapolated = float(np.exp(logc) * mib ** k)
    after = median_time(lambda: json_depth(attack_body(mib)), repeat=5)
    rows = [(f"{n >> 10} KiB", "main's expression, run", f"{t:.3f} s") for n, t in zip(sizes, before)]
    rows.append(("1 MiB", f"main's expression, extrapolated (t ~ n^{k:.2f})", f"{extrapolated:,.0f} s"))
    rows.append(("1 MiB", "this tree's json_depth, run (median of 5)", f"{after * 1e3:.0f} ms"))
    return rows


@contextmanager
def server(tree: Path, db: str, **env):
    port = free_port()
    e = {**{k: v for k, v in os.environ.items() if not k.startswith("HOPPER_")}, "PYTHONPATH": str(tree),
         "HOPPER_DATABASE_URL": db, "HOPPER_RUN_JOBS": "false", "HOPPER_API_TOKEN": TOKEN,
         "HOPPER_PLAN_RATE_LIMIT": "none", "HOPPER_PLAN_CONCURRENCY": "2", "HOPPER_TRUSTED_PROXIES": "127.0.0.1",
         **env}
    argv = [sys.executable, "-m", "uvicorn", "service.api.app:app_from_environment", "--factory", "--host", "127.0.0.1",
            "--port", str(port), "--log-level", "warning", "--proxy-headers", "--forwarded-allow-ips", "127.0.0.1"]
    with served(argv, port, timeout=120, env=e, cwd=str(tree), stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL) as base:
        yield base, port


def stalled_bodies(tree: Path, db: str) -> tuple:
    import httpx

    with server(tree, db) as (base, port):
        socks = []
        for _ in range(32):
            s = socket.create_connection(("127.0.0.1", port))
            s.sendall(b"POST /jobs/optimise HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                      b"Content-Length: 1000\r\n\r\n{\"kind\"")
            socks.append(s)
        t_stall = time.monotonic()
        time.sleep(1.0)
        statuses, times = [], []
        with httpx.Client(base_url=base, timeout=30.0) as c:
            for _ in range(30):
                t0 = time.perf_counter()
                statuses.append(c.get("/plans", headers={"Authorization": f"Bearer {TOKEN}"}).status_code)
                times.append(time.perf_counter() - t0)
        answered = []
        for s in socks:  # when each stalled body was answered (or 30 s without an answer)
            s.settimeout(max(0.1, t_stall + 30 - time.monotonic()))
            try:
                line = s.recv(200).split(b"\r\n", 1)[0].decode()
                answered.append((line.split(" ", 2)[1] if line else "closed", time.monotonic() - t_stall))
            except socket.timeout:
                answered.append(("none in 30 s", None))
            s.close()
    ok = sum(s == 200 for s in statuses)
    codes = sorted({a for a, _ in answered})
    waits = [t for _, t in answered if t is not None]
    return (f"{ok}/30 answered 200 ({', '.join(f'{statuses.count(s)} x {s}' for s in sorted(set(statuses)))})",
            f"{statistics.median(times) * 1e3:.1f} ms", ", ".join(f"{sum(a == c for a, _ in answered)} x {c}" for c in codes),
            f"{statistics.median(waits):.1f} s" if waits else "-")


def slot_share(tree: Path, db: str, seconds: float) -> tuple:
    import httpx

    with server(tree, db) as (base, _):
        stop = threading.Event()
        anonymous = []

        def load(k):
            with httpx.Client(base_url=base, timeout=60.0, headers={"X-Forwarded-For": f"198.51.100.{k + 1}"}) as c:
                while not stop.is_set():
                    r = c.post("/plan", json={**HARD, "seed": k})
                    anonymous.append(r.status_code)

        threads = [threading.Thread(target=load, args=(k,)) for k in range(6)]
        for t in threads:
            t.start()
        time.sleep(2.0)  # the load holds its slots
        plans, plan_t, control, control_t = [], [], [], []
        deadline = time.monotonic() + seconds
        auth = {"Authorization": f"Bearer {TOKEN}"}
        with httpx.Client(base_url=base, timeout=60.0) as c:
            seed = 0
            while time.monotonic() < deadline:
                seed += 1
                t0 = time.perf_counter()
                r = c.post("/plan", json={**PAPER, "seed": seed}, headers=auth)
                plan_t.append(time.perf_counter() - t0)
                plans.append(r.json()["status"] if r.status_code == 200 else str(r.status_code))
                t0 = time.perf_counter()
                r = c.post("/control", json=CONTROL, headers={"X-Forwarded-For": "198.51.100.200"})
                control_t.append(time.perf_counter() - t0)
                control.append(r.status_code)
        stop.set()
        for t in threads:
            t.join(timeout=60)
    found = plans.count("found")
    return (f"{found}/{len(plans)} found", ", ".join(f"{plans.count(s)} x {s}" for s in sorted(set(plans)) if s != "found")
            or "-", f"{statistics.median(plan_t) * 1e3:.0f} ms",
            f"{control.count(200)}/{len(control)} answered 200", f"{statistics.median(control_t) * 1e3:.0f} ms",
            f"{len(anonymous)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", type=Path, help="main's tree before the security pass (git archive \"$(git rev-parse ':/Merge branch .issue-28.')^1\" | tar -x -C DIR)")
    ap.add_argument("--db", help="a store with a trained policy (default: build one)")
    ap.add_argument("--seconds", type=float, default=30.0, help="how long the token holder plans under load")
    args = ap.parse_args()
    print(f"machine: {machine()}\n")
    print("## 1. the JSON-depth guard on the attack body (an unterminated string of escaped quotes)\n")
    print(markdown_table(("body", "scan", "time"), freeze_times()))
    url = args.db
    if url is None:
        tmp = Path(tempfile.mkdtemp(prefix="hopper-bench-security-"))
        url = f"sqlite:///{tmp / 'security.db'}"
        from db.store import Store
        from tests.helpers import store_paper_table
        from tests.service.api.conftest import PLAN_CONFIG
        from workers.train import train_policy

        store = Store(url)
        store.migrate()
        store_paper_table(store)  # the paper's 735 rows, and the suite's quick policy on them
        train_policy(store, config=PLAN_CONFIG, checkpoint_dir=tmp / "ck")
        store.close()
    trees = ([("before (main before the security pass)", args.before)] if args.before else []) + [("after (this tree)", REPO)]
    print("\n## 2. 32 stalled request bodies, then 30 GET /plans with the token\n")
    print(markdown_table(("server", "GET /plans", "median latency", "the stalled bodies' answers",
                          "median time to that answer"), [(name, *stalled_bodies(tree, url)) for name, tree in trees]))
    print(f"\n## 3. a token holder's plans and a robot's /control under 6 anonymous clients' 10 s plans "
          f"({args.seconds:g} s)\n")
    print(markdown_table(("server", "token holder's plans", "the others", "median plan latency", "/control",
                          "median /control latency", "anonymous requests answered"),
                         [(name, *slot_share(tree, url, args.seconds)) for name, tree in trees]))


if __name__ == "__main__":
    main()
