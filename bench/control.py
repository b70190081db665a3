"""POST /control through `hopper serve` (issue 17: p50 <= 5 ms for `online`), sequential, keep-alive.

    .venv/bin/python -m bench.control --db URL [--n 300]

States drawn uniformly in the ellipse V <= 1 of the paper's seven fixed points (seeded), each asked with
method policy and online; the time is the client's, request sent to answer read.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from bench._common import machine, markdown_table, serving

REPO = Path(__file__).resolve().parents[1]
HOPPER = str(REPO / ".venv" / "bin" / "hopper")


def main() -> None:
    import httpx
    import numpy as np

    from workers.model import OrbitalLyapunov
    from workers.reference_data import PAPER_FIXED_POINTS

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--db", required=True)
    ap.add_argument("--n", type=int, default=300)
    args = ap.parse_args()
    L, rng = OrbitalLyapunov(), np.random.default_rng(0)
    cases = []
    while len(cases) < args.n:
        fp = PAPER_FIXED_POINTS[len(cases) % len(PAPER_FIXED_POINTS)]
        a, r = rng.uniform(0, 2 * np.pi), np.sqrt(rng.uniform(0, 1))
        x = [fp[0] + r * L.s1 * np.cos(a), fp[1] + r * L.s2 * np.sin(a)]
        if x[1] > 1.02:
            cases.append((x, list(fp)))
    rows = []
    with serving(args.db, HOPPER) as base, httpx.Client(base_url=base, timeout=30) as c:
        for method in ("policy", "online"):
            for x, fp in cases[:20]:  # warm-up
                c.post("/control", json={"state": x, "fixed_point": fp, "method": method}).raise_for_status()
            client, server, met, targets = [], [], 0, {}
            for x, fp in cases:
                t0 = time.perf_counter()
                r = c.post("/control", json={"state": x, "fixed_point": fp, "method": method})
                client.append((time.perf_counter() - t0) * 1000)
                r.raise_for_status()
                out = r.json()
                server.append(out["elapsed_ms"])
                met += out["decay_met"]
                targets[out["target"] or "-"] = targets.get(out["target"] or "-", 0) + 1
            q = statistics.quantiles(client, n=100)
            rows.append((method, len(cases), f"{statistics.median(client):.2f}", f"{q[98]:.2f}",
                         f"{statistics.median(server):.2f}", f"{100 * met / len(cases):.1f} %",
                         ", ".join(f"{k}: {v}" for k, v in targets.items())))
    print(f"machine: {machine()}\n")
    print(markdown_table(("method", "requests", "p50 ms (client)", "p99 ms", "p50 ms in the server", "decay met",
                          "targets"), rows))


if __name__ == "__main__":
    main()
