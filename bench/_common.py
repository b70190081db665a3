"""Helpers shared by the benchmarks: machine description and robust timing (medians)."""

from __future__ import annotations

import os
import platform
import socket
import statistics
import subprocess
import time
from contextlib import contextmanager


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    mem = ""
    try:
        with open("/proc/meminfo") as f:
            kb = int(f.readline().split()[1])
            mem = f", {kb / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return f"{cpu}, {os.cpu_count()} cores{mem}, Python {platform.python_version()}"


def median_time(fn, repeat: int = 7, number: int = 1) -> float:
    """Median over `repeat` runs of the time of `number` calls, divided by `number` (seconds)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def markdown_table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_healthy(base: str, timeout: float = 60.0) -> None:
    """Until GET /health at base answers 200; SystemExit after timeout."""
    import httpx

    deadline = time.time() + timeout
    while True:
        try:
            if httpx.get(f"{base}/health").status_code == 200:
                return
        except httpx.TransportError:
            pass
        if time.time() > deadline:
            raise SystemExit("the server did not come up")
        time.sleep(0.2)


def fresh_database(server: str, name: str, hopper: str) -> str:
    """An empty, migrated Postgres database `name` on server (dropped first if it exists); its URL."""
    import psycopg

    with psycopg.connect(f"{server}/postgres", autocommit=True) as c:
        c.execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")
        c.execute(f"CREATE DATABASE {name}")
    url = f"{server}/{name}"
    subprocess.run([hopper, "db", "upgrade", "--db", url], check=True, capture_output=True)
    return url


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the bench that started it dies (a bench killed by a signal
    runs no `finally`, and left its server serving: seen once)."""
    import ctypes
    import signal

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass  # not Linux: the finally below is all there is


@contextmanager
def serving(url: str, hopper: str, workers: int = 1):
    """`hopper serve --workers N` on a free loopback port, on the store at url (jobs off, no rate limit on
    anonymous plans: a bench measures the server, not the limiter); yields its base URL."""
    port = free_port()
    env = {**os.environ, "HOPPER_RUN_JOBS": "false", "HOPPER_PLAN_RATE_LIMIT": "none"}
    proc = subprocess.Popen([hopper, "serve", "--port", str(port), "--workers", str(workers), "--db", url], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent)
    base = f"http://127.0.0.1:{port}"
    try:
        wait_healthy(base)
        yield base
    finally:
        proc.terminate()
        proc.wait(timeout=30)
