"""Helpers shared by the benchmarks: machine description and robust timing (medians)."""

from __future__ import annotations

import os
import platform
import socket
import statistics
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path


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


def publish(text: str, out: str, title: str) -> None:
    """Print a bench's output and write it into its results page `out` (the notes above the output stay)."""
    from tools.results_page import write_output

    print(text)
    page = Path(out)
    write_output(page.stem, text, title=title, folder=page.parent)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
        pass  # not Linux: the end of the served block is all there is


@contextmanager
def serving(url: str, hopper: str, workers: int = 1):
    """`hopper serve --workers N` on a free loopback port, on the store at url (jobs off, no rate limit on
    anonymous plans: a bench measures the server, not the limiter); yields its base URL."""
    from tests.helpers import served

    port = free_port()
    env = {**os.environ, "HOPPER_RUN_JOBS": "false", "HOPPER_PLAN_RATE_LIMIT": "none"}
    with served([hopper, "serve", "--port", str(port), "--workers", str(workers), "--db", url], port, timeout=60,
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent) as base:
        yield base


# The fixtures the planning benches share, loaded once per process (the initializer of a bench's Pool).
_loaded: dict = {}


def open_store(url: str) -> None:
    """Load the store's policy and its verified funnels (workers/funnels.py), when it holds them, for
    policy() and planner_config() in this process."""
    from db.store import Store
    from service.planning.space import VerifiedFunnels
    from workers.policy import load_policy

    store = Store(url)
    policy = load_policy(store)
    levels = store.funnels.levels(policy.policy_id)
    _loaded.update(policy=policy, funnels=VerifiedFunnels(points=tuple((a, b) for a, b, _ in levels),
                                                          levels=tuple(c for *_, c in levels)) if levels else None)


def policy():
    """The policy of the store open_store loaded in this process."""
    return _loaded["policy"]


def planner_config(planner: str, max_step_v=None, verified: bool = False, clearance=None):
    """The planner configuration of a bench's plans; verified: composed over the store's verified funnels."""
    from service.planning.planners import PlannerConfig

    if verified and _loaded["funnels"] is None:
        raise SystemExit("the store holds no verified funnels for its policy: run `hopper validate --funnels` first")
    return PlannerConfig(planner=planner, max_step_v=max_step_v, funnels=_loaded["funnels"] if verified else None,
                         clearance=clearance)


def add_pair_arguments(ap) -> None:
    ap.add_argument("--pairs", type=int, default=0, help="seeded random start/goal pairs across the box in place of "
                    "the paper's four scenarios")
    ap.add_argument("--pair-seed", type=int, default=1)


def scenarios(pairs: int = 0, pair_seed: int = 1) -> list:
    """The paper's four (start, goal), or `pairs` seeded random ones across the box (scenarios.random_pairs)."""
    from service.planning.scenarios import random_pairs
    from workers.reference_data import PAPER_SCENARIOS

    return random_pairs(pairs, pair_seed) if pairs else [(s, g) for s, g, _ in PAPER_SCENARIOS]


def describe(pairs: int, pair_seed: int) -> str:
    return f"{pairs} random start/goal pairs (--pair-seed {pair_seed})" if pairs else "the paper's four scenarios"


def plans_for(planner: str, n: int, max_step_v=None, verified: bool = False, clearance=None, pairs=None):
    """(start, goal, seed, result) of n plans (seeds 0..n-1) per pair by the policy. The planner itself, not
    the plan use case: these plans are not stored, and a bench's plans keep the planner's own budget."""
    from service.planning.planners import build_planner

    p = build_planner(policy(), config=planner_config(planner, max_step_v, verified, clearance))
    out = []
    for s, g in pairs or scenarios():
        for seed in range(n):
            r = p.plan(s, g, seed=seed, include_tree=False)
            out.append((s, g, seed, r))
    return out


def composition(plans) -> str:
    """How the found plans end: the share whose last fixed point lies outside the goal region, and the plans
    with a step on an extrapolated funnel (outside the policy's training hull)."""
    from service.planning.goal import GoalRegion

    found = [(g, r) for _, g, _, r in plans if r.found and r.steps]
    outside = sum(not GoalRegion(g).reached(r.steps[-1].fixed_point) for g, r in found)
    extrapolated = sum(bool(r.extrapolated_steps) for _, r in found)
    return (f"last fixed point outside the goal region: {outside} of {len(found)} found plans; "
            f"plans with a step on an extrapolated funnel: {extrapolated} of {len(found)}")
