"""Benchmark of the training job: both training setups, validation tables, training and inference times.

    .venv/bin/python -m bench.policy [--paper-db URL] [--dense-db URL] [--box-db URL] [--sample N] [--cpus N]

Without the --paper-db and --dense-db options it first builds those tables with `hopper optimise` (as in
bench/optimise.py) into a temporary folder; a whole-box table (bench/scale.py's 270k) is trained on only
when --box-db names it. Every table is fitted on all its feasible rows (--sample N: on a seeded N of them). Targets (issue 4): paper table -> (3.5, 1.3) and
(2, 1.7) 100 % < 0.3 and >= 90 % < 0.1, (7, 1.3) at least the paper's 98.0 % / 67.6 %;
dense table -> >= 99.5 % < 0.3 and >= 95 % < 0.1 on the three cycles and on 20 seeded random
cycles, no V increasing over 10 further steps; training <= 60 s / <= 5 min; inference
<= 5 ms for 451 rows and <= 100 us for one row.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench._common import machine, markdown_table, median_time
from bench.optimise import DENSE_ARGS

HOPPER = str(Path(sys.executable).parent / "hopper")
PAPER_7_13 = {"below_0_1": 0.676, "below_0_3": 0.980}


def build(db: Path, args: list[str]) -> str:
    url = f"sqlite:///{db}"
    subprocess.run([HOPPER, "optimise", *args, "--db", url, "--json"], check=True, capture_output=True)
    return url


def random_cycles(n: int = 20, seed: int = 0) -> list[tuple[float, float]]:
    rng = np.random.default_rng(seed)
    return [(float(a), float(b)) for a, b in zip(rng.uniform(1.5, 6.5, n), rng.uniform(1.25, 1.75, n))]


TARGETS = {"paper": "60 s", "dense": "5 min", "box": "10 min"}


def fit_line(meta: dict) -> str:
    """What the fit did: the split, and per member its epochs, steps, why it stopped, L-BFGS iterations."""
    fit = meta.get("fit")
    if fit is None:
        return "fit: full-batch (a checkpoint from before early stopping)"
    sp = fit["split"]
    members = "; ".join(f"{m['epochs']} epochs / {m['steps']} steps of {m['batch_size']} ({m['stopped']}), "
                        f"L-BFGS {m['lbfgs_iterations']}" for m in fit["members"])
    held = meta["loss"].get("held_out")
    there = f" (loss there {held:.3e})" if held is not None else ""
    return f"fit: {sp['n_train']} rows trained on, {sp['n_held_out']} held out{there}; members: {members}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--paper-db")
    ap.add_argument("--dense-db")
    ap.add_argument("--box-db", help="a whole-box table (e.g. bench/scale.py's 270k) to train on as well")
    ap.add_argument("--sample", type=int, help="fit on a seeded sample of N feasible rows (default: all)")
    ap.add_argument("--cpus", type=int, help="threads for the fit (default: one per member)")
    args = ap.parse_args()

    from db.store import Store
    from workers.policy import load_policy
    from workers.train import TrainConfig, train_policy
    from workers.validate import policy_controller, validate_controller

    tmp = Path(tempfile.mkdtemp(prefix="hopper-bench-policy-"))
    urls = {"paper": args.paper_db or build(tmp / "paper.db", ["--paper"]),
            "dense": args.dense_db or build(tmp / "dense.db", DENSE_ARGS)}
    if args.box_db:
        urls["box"] = args.box_db
    config = TrainConfig(max_rows=args.sample, cpus=args.cpus)
    print(f"machine: {machine()}\n")
    for name, url in urls.items():
        store = Store(url)
        t0 = time.perf_counter()
        out = train_policy(store, config=config, checkpoint_dir=tmp / "checkpoints")
        wall = time.perf_counter() - t0
        pol = load_policy(store, out.policy_id)
        cycles = list(TrainConfig().validation_points) + (random_cycles() if name != "paper" else [])
        results = [validate_controller(policy_controller(pol), fp) for fp in cycles]
        print(f"## trained on the {name} table: {out.n_rows} rows, training {out.train_seconds:.1f} s "
              f"(with validation and storing {wall:.1f} s), target <= {TARGETS[name]}\n")
        print(fit_line(pol.meta) + "\n")
        rows = []
        for r in results[:3]:
            extra = ""
            if r.fixed_point == (7.0, 1.3):
                extra = f" (paper's policy {100 * PAPER_7_13['below_0_1']:.1f} % / {100 * PAPER_7_13['below_0_3']:.1f} %)"
            rows.append((f"({r.fixed_point[0]:g}, {r.fixed_point[1]:g})", r.n, f"{100 * r.below_0_1:.1f} %",
                         f"{100 * r.below_0_3:.1f} %" + extra, f"{100 * r.decreased:.1f} %", f"{r.max_v_next:.3f}",
                         r.n_increasing, f"{r.v_final_median:.1e}"))
        if name != "paper":
            rest = results[3:]
            rows.append(("20 random cycles (worst)", sum(r.n for r in rest), f"{100 * min(r.below_0_1 for r in rest):.1f} %",
                         f"{100 * min(r.below_0_3 for r in rest):.1f} %", f"{100 * min(r.decreased for r in rest):.1f} %",
                         f"{max(r.max_v_next for r in rest):.3f}", sum(r.n_increasing for r in rest),
                         f"{max(r.v_final_median for r in rest):.1e}"))
        print(markdown_table(("validation cycle", "n", "V_k+1 < 0.1", "V_k+1 < 0.3", "V decreased", "max V_k+1",
                              "V rose in 10 further steps", "median V after them"), rows))
        print()
    # inference: the numpy forward pass of the last policy
    xi = np.tile([3.5, 1.3], (451, 1))
    xk = xi + np.random.default_rng(1).normal(0, 0.2, (451, 2))
    t451 = median_time(lambda: pol(xi, xk), repeat=9, number=50)
    t1 = median_time(lambda: pol(xi[0], xk[0]), repeat=9, number=2000)
    print(markdown_table(("inference", "median", "target"), [
        ("451 rows", f"{t451 * 1e3:.3f} ms", "<= 5 ms"), ("1 row", f"{t1 * 1e6:.1f} µs", "<= 100 µs")]))


if __name__ == "__main__":
    main()
