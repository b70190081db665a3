"""Benchmark of planning: the paper's four scenarios per planner (verified), and POST /plan latency through uvicorn.

    .venv/bin/python -m bench.plan [--db URL] [--requests 1000]

Without --db it builds the paper table (`hopper optimise --paper`) and trains a policy on it
in a temporary folder. Latency: `hopper serve` on 127.0.0.1 in a subprocess, 100 warm-up
requests, then --requests sequential requests over the four scenarios (seeds vary), timed by
the client (keep-alive). Targets (issue 5): every plan found and verified, median steps <= the
paper's (5, 5, 5, 6); p50 <= 20 ms, p99 <= 100 ms; the server's time beyond planning <= 2 ms at p50.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench._common import machine, markdown_table, serving

HOPPER = str(Path(sys.executable).parent / "hopper")


def latency(url: str, n: int) -> tuple[float, float, float, float, float]:
    """p50 and p99 of the client's latency, the plans found, and the p50 of the server's time
    (its Server-Timing header: from the request's arrival to its answer) less the planner's own
    elapsed_ms: what a plan request costs beyond planning (validation, the log's insert, serialising)."""
    import httpx

    from workers.reference_data import PAPER_SCENARIOS

    with serving(url, HOPPER) as base, httpx.Client(base_url=base, timeout=10.0) as c:
        bodies = [{"start": list(s), "goal": list(g), "seed": k} for k in range(1000) for s, g, _ in PAPER_SCENARIOS]
        for b in bodies[:100]:
            c.post("/plan", json=b).raise_for_status()
        times, found, beyond, server = [], 0, [], []
        for b in bodies[100:100 + n]:
            t0 = time.perf_counter()
            r = c.post("/plan", json=b)
            times.append(time.perf_counter() - t0)
            r.raise_for_status()
            found += r.json()["found"]
            server.append(float(r.headers["server-timing"].split("dur=")[1]))
            beyond.append(server[-1] - r.json()["elapsed_ms"])
    t = np.array(times) * 1e3
    return (float(np.percentile(t, 50)), float(np.percentile(t, 99)), found / len(t), float(np.median(server)),
            float(np.median(beyond)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", help="a store with a trained policy (default: build one)")
    ap.add_argument("--requests", type=int, default=1000)
    ap.add_argument("--optimal", action="store_true", help="instead: SST against rrt-goal, rrt-robust and OMPL "
                    "(bench/optimal.py; the options after --optimal are its own)")
    args, rest = ap.parse_known_args()
    if args.optimal:
        from bench import optimal

        sys.argv = [str(Path(optimal.__file__))] + (["--db", args.db] if args.db else []) + rest
        return optimal.main()
    if rest:
        ap.error(f"unrecognized arguments: {' '.join(rest)}")

    from service.planning.planners import PLANNERS
    from service.settings import Settings
    from service.usecases.context import open_context
    from service.usecases.scenarios import ScenariosRequest, run_paper_scenarios

    url = args.db
    if url is None:
        tmp = Path(tempfile.mkdtemp(prefix="hopper-bench-plan-"))
        url = f"sqlite:///{tmp / 'plan.db'}"
        subprocess.run([HOPPER, "optimise", "--paper", "--db", url, "--json"], check=True, capture_output=True)
        subprocess.run([HOPPER, "train", "--no-funnels", "--db", url, "--checkpoint-dir", str(tmp / "ck"), "--json"],
                       check=True, capture_output=True)
    ctx = open_context(Settings(database_url=url))
    pol = ctx.policies.get(None)
    rows = [r.model_dump() for r in run_paper_scenarios(ctx, ScenariosRequest(planners=list(PLANNERS))).rows]
    ctx.close()
    print(f"machine: {machine()}\n")
    print(f"## the paper's scenarios, seeds 0-9, N_p = 1000, policy {pol.policy_id} "
          f"(trained on {pol.meta['trained_on']['n_rows']} rows of jobs {pol.meta['trained_on']['job_ids']})\n")
    print(markdown_table(("planner", "start -> goal", "found", "verified (reference path)", "steps: median (range)",
                          "paper", "median ms"), [
        (r["planner"], "({:g}, {:g}) -> ({:g}, {:g})".format(*r["start"], *r["goal"]), f"{r['found']}/{r['n']}",
         f"{r['verified']}/{r['n']}", f"{r['median_steps']:g} ({r['min_steps']}-{r['max_steps']})"
         if r["median_steps"] is not None else "-", r["paper_steps"], f"{r['median_ms']:.1f}") for r in rows]))
    p50, p99, found, server, beyond = latency(url, args.requests)
    print(f"\n## POST /plan through uvicorn (127.0.0.1, sequential, keep-alive, {args.requests} requests after "
          f"100 warm-up)\n")
    print(markdown_table(("figure", "measured", "target"), [
        ("p50 latency", f"{p50:.1f} ms", "<= 20 ms"), ("p99 latency", f"{p99:.1f} ms", "<= 100 ms"),
        ("plans found", f"{100 * found:.1f} %", ""), ("p50 server time (Server-Timing)", f"{server:.2f} ms", ""),
        ("p50 server time beyond planning (less elapsed_ms)", f"{beyond:.2f} ms", "<= 2 ms")]))


if __name__ == "__main__":
    main()
