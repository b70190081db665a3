"""A job's fixed cost (issue 33): the 1,080-row `hopper optimise` of bench/scale.py (60 fixed points, 3 x 6
initial conditions each), timed from process start to exit, run here and handed to a runner that is up.

    .venv/bin/python -m bench.handoff [--server postgresql://postgres@127.0.0.1:5432] [--repeat 3] [--out PAGE]
                                      [--cases computed,stored,runner]

Cases, medians of --repeat runs each, on a fresh Postgres database `hopper_bench_handoff`:

  here, cycles computed   `hopper optimise --here` on a store without the cycles (as before issue 33: the job's
                          private Ray cluster started and stopped, its 60 limit cycles computed); the database
                          is made fresh before each run
  here, cycles stored     `hopper optimise --here` on the store that holds them (read, not recomputed)
  runner up, warm         `hopper optimise` with a `hopper runner` up on the store (its Ray cluster started and one
                          job already run), which it hands the job to

Figure: the warm runner case <= 3 s end to end. The machine's load (uptime) is printed with the times.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench._common import fresh_database, machine, markdown_table, publish

HOPPER = str(Path(sys.executable).parent / "hopper")
DB_NAME = "hopper_bench_handoff"
ARGS = ["optimise", "--fixed-grid", "1:7:10,1.2:1.8:6", "--grid", "3x6"]  # bench/scale.py's 1k: 1,080 rows


def load() -> str:
    return "load average " + ", ".join(f"{x:.1f}" for x in os.getloadavg())


def timed(url: str, *extra: str) -> dict:
    """One `hopper optimise` from process start to exit; its JSON answer and what it said it did."""
    t0 = time.perf_counter()
    proc = subprocess.run([HOPPER, *ARGS, "--db", url, "--json", *extra], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"hopper optimise failed:\n{proc.stderr[-3000:]}")
    out = json.loads(proc.stdout)
    rows = out["job"]["n_done"]
    assert rows == 1080, rows
    return {"wall": wall, "job_s": out["elapsed"], "ran": out["ran"],
            "stored_cycles": out["job"]["result"]["stored_cycles"]}


def runner_up(url: str) -> subprocess.Popen:
    from db.store import Store

    proc = subprocess.Popen([HOPPER, "runner", "--db", url], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    store = Store(url)
    try:
        deadline = time.monotonic() + 300
        while not store.runners.alive(within=10):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"the runner did not come up:\n{proc.communicate()[1][-3000:]}")
            time.sleep(0.2)
    finally:
        store.close()
    return proc


def case(name: str, runs: list[dict]) -> tuple:
    walls = [r["wall"] for r in runs]
    return (name, len(runs), f"{statistics.median(walls):.2f}", f"{min(walls):.2f}-{max(walls):.2f}",
            f"{statistics.median(r['job_s'] for r in runs):.2f}", runs[-1]["stored_cycles"], runs[-1]["ran"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--server", default="postgresql://postgres@127.0.0.1:5432")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default=None, help="write the output into this results page")
    ap.add_argument("--cases", default="computed,stored,runner", help="which cases, of computed, stored, runner")
    a = ap.parse_args()
    cases = set(a.cases.split(","))
    loads, rows = [load()], []
    url = fresh_database(a.server, DB_NAME, HOPPER)
    if "computed" in cases:
        cold = []
        for k in range(a.repeat):
            url = fresh_database(a.server, DB_NAME, HOPPER) if k else url
            cold.append(timed(url, "--here"))
        rows.append(case("here, cycles computed", cold))
    if cases & {"stored", "runner"} and "computed" not in cases:
        timed(url, "--here")  # the store's cycles, untimed
    if "stored" in cases:
        rows.append(case("here, cycles stored", [timed(url, "--here") for _ in range(a.repeat)]))
        loads.append(load())
    if "runner" in cases:
        runner = runner_up(url)
        try:
            timed(url)  # the runner's first job: its workers warm
            handed = [timed(url) for _ in range(a.repeat)]
        finally:
            os.killpg(runner.pid, signal.SIGTERM)
            runner.communicate(timeout=120)
        rows.append(case("runner up, warm", handed))
    loads.append(load())
    text = "\n".join([
        f"machine: {machine()}", "",
        f"### `hopper {' '.join(ARGS)}` (1,080 rows) into Postgres, process start to exit", "",
        markdown_table(("case", "runs", "median s", "range s", "job s (driver)", "cycles read", "said"), rows), "",
        f"the machine's load while it ran: {'; '.join(loads)} (2 cores: the absolute times are this load's)",
    ])
    if a.out:
        publish(text, a.out, title="The job's fixed cost")
    else:
        print(text)


if __name__ == "__main__":
    main()
