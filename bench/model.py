"""Benchmark of the apex-to-apex map: time per trajectory and accuracy of the fast path.

    .venv/bin/python -m bench.model [--check N]

Targets (issue 2): <= 5 us per trajectory amortised at N = 4096, <= 20 us for one call,
largest deviation of the fast path from the reference <= 1e-7 over 4096 random cases.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench._common import machine, markdown_table, median_time
from workers.model import apex_map


def random_cases(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """States and controls over the range the optimiser and planner use."""
    rng = np.random.default_rng(seed)
    x = np.c_[rng.uniform(0.5, 7.5, n), rng.uniform(1.05, 2.0, n)]
    u = np.c_[rng.uniform(0.0, 0.6, n), rng.uniform(0.0, 3000.0, n), rng.uniform(0.0, 3000.0, n)]
    return x, u


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", type=int, default=4096, help="random cases compared with the reference path")
    args = ap.parse_args()

    x, u = random_cases(4096, seed=0)
    apex_map(x[:1], u[:1])  # compile / load the numba cache outside the timings
    apex_map(x, u, parallel=True)
    rows = []
    per = {}
    for n in (1, 64, 4096):
        reps = max(1, 20000 // n)
        for threads in ((False,) if n < 4096 else (False, True)):
            t = median_time(lambda: apex_map(x[:n], u[:n], parallel=threads), repeat=7, number=reps) / n
            label = f"fast, N={n}" + (", 2 threads" if threads else "")
            per[label] = t
            rows.append((label, f"{t * 1e6:.2f}"))
    t_ref = median_time(lambda: apex_map(x[:1], u[:1], method="reference"), repeat=7, number=3)
    rows.append(("reference (solve_ivp DOP853, rtol 1e-12), N=1", f"{t_ref * 1e6:.0f}"))
    rows = [(label, us, f"{t_ref / per[label]:.0f}x" if label in per else "1x") for label, us in rows]

    t0 = time.perf_counter()
    xc, uc = random_cases(args.check, seed=1)
    fast, ref = apex_map(xc, uc), apex_map(xc, uc, method="reference")
    same_status = bool(np.array_equal(fast.status, ref.status))
    ok = ref.ok & fast.ok
    dev = float(np.abs(fast.next_states[ok] - ref.next_states[ok]).max())
    dev_mcot = float(np.abs(fast.mcot[ok] / ref.mcot[ok] - 1).max())
    check_s = time.perf_counter() - t0

    print(f"machine: {machine()}\n")
    print(markdown_table(("path", "µs per trajectory (median)", "speed-up over reference"), rows))
    print()
    print(f"accuracy over {args.check} random cases ({int(ok.sum())} completed steps, statuses identical: {same_status}):")
    print(f"  largest |fast - reference| in the next apex state: {dev:.1e}  (target <= 1e-7)")
    print(f"  largest relative MCOT deviation:                  {dev_mcot:.1e}")
    print(f"  (check took {check_s:.0f} s)")
    amort = per["fast, N=4096, 2 threads"]
    single = per["fast, N=1"]
    print(f"\ntargets: amortised {amort * 1e6:.2f} µs <= 5 µs: {'met' if amort <= 5e-6 else 'MISSED'}; "
          f"single {single * 1e6:.1f} µs <= 20 µs: {'met' if single <= 20e-6 else 'MISSED'}; "
          f"deviation {dev:.1e} <= 1e-7: {'met' if dev <= 1e-7 else 'MISSED'}")


if __name__ == "__main__":
    main()
