"""An execute job's trials in one Ray task against fanned out over Ray tasks (issue 30).

    .venv/bin/python -m bench.execution_job [--trials 200] [--repeat 3] [--cpus 2]

A fresh SQLite store with the paper's table and a policy trained on it as the use-case tests train
theirs (tests/service/usecases/conftest.py: QUICK_POLICY); one rrt-robust plan of the paper's first
scenario; then, alternating, the same execute job (feedback, the reference plant, pushes sigma 0.3)
driven in a Ray task of a private cluster of --cpus CPUs as a runner drives it: its trials one after
another in that task (fan_out=False, the driver before issue 30), or in chunks over Ray tasks
(fan_out=True, the default chunk size). The time is the driver task's, submission to its end,
the execution stored; its median over --repeat runs of each. Every run's stored trials are
compared with the first one's (every step, without the controller's timing).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from bench._common import machine, markdown_table


def _drive(database_url: str, job_id: int, fan_out: bool) -> None:
    """The runner's Ray task body for an execute job (service.runner.drivers.run_stored_job_task), fan-out chosen."""
    from db.store import Store
    from service.runner.execute import run_execution_job

    store = Store(database_url)
    try:
        run_execution_job(store, job_id, fan_out=fan_out)
    finally:
        store.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cpus", type=int, default=2)
    args = ap.parse_args()

    import ray

    from service.settings import Settings
    from service.usecases import executions, plans
    from service.usecases.context import open_context
    from service.runner.trial_fanout import chunk_size_for
    from tests.helpers import physics, store_paper_table
    from tests.service.usecases.conftest import QUICK_POLICY
    from workers.raycluster import ensure_ray
    from workers.reference_data import PAPER_SCENARIOS
    from workers.train import train_policy

    work = Path(tempfile.mkdtemp(prefix="bench-execution-job-"))
    url = f"sqlite:///{work / 'bench.db'}"
    ctx = open_context(Settings(database_url=url, checkpoint_dir=str(work / "ck"), run_jobs=False,
                                sync_execution_steps=0), migrate=True)
    store_paper_table(ctx.store)
    train_policy(ctx.store, config=QUICK_POLICY, checkpoint_dir=work / "ck")
    start, goal, _ = PAPER_SCENARIOS[0]
    plan = plans.make_plan(ctx, plans.plan_request(start=start, goal=goal, seed=0, planner="rrt-robust"))
    assert plan.found, plan.status
    req = executions.ExecutionRequest(trials=args.trials, push_sigma=0.3, plant="reference", seed=0)

    ensure_ray(num_cpus=args.cpus)
    task = ray.remote(num_cpus=0)(_drive)  # as the runner's: the driver waits, its chunks take the CPUs
    times: dict[bool, list[float]] = {False: [], True: []}
    reference = None
    for _ in range(args.repeat):
        for fan_out in (False, True):
            job = executions.request_execution(ctx, plan.id, req)
            t0 = time.perf_counter()
            ray.get(task.remote(url, job.id, fan_out))
            times[fan_out].append(time.perf_counter() - t0)
            done = ctx.store.jobs.require(job.id)
            assert done.status.value == "completed", (done.status, done.error)
            trials = physics(executions.get_execution(ctx, done.result["execution_id"]).trials)
            reference = reference or trials
            assert trials == reference, "a run's trials differ from the first run's"
    ray.shutdown()
    ctx.close()

    one, fanned = statistics.median(times[False]), statistics.median(times[True])
    chunk = chunk_size_for(args.trials, args.cpus)
    print(f"machine: {machine()}; a private Ray cluster of {args.cpus} CPUs")
    print(f"plan: rrt-robust, {start} -> {goal}, {len(plan.steps)} steps; {args.trials} trials, feedback, "
          f"reference plant, push sigma 0.3; every run's trials identical: yes")
    print()
    print(markdown_table(["driver", "runs (s)", "median (s)"], [
        ("one task, trials one after another", ", ".join(f"{t:.2f}" for t in times[False]), f"{one:.2f}"),
        (f"fanned out, chunks of {chunk} trials", ", ".join(f"{t:.2f}" for t in times[True]), f"{fanned:.2f}"),
    ]))
    print()
    print(f"one task / fanned out: {one / fanned:.2f}x")


if __name__ == "__main__":
    main()
