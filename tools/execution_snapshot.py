"""Executions of a fixed set, written as JSON, to show that a refactor of the job drivers changes no execution.

    python -m tools.execution_snapshot --checkpoint /tmp/quick.safetensors --out /tmp/executions-before.json
    ... change the drivers ...
    python -m tools.execution_snapshot --checkpoint /tmp/quick.safetensors --out /tmp/executions-after.json
    cmp /tmp/executions-before.json /tmp/executions-after.json

On a fresh SQLite store holding the paper's table and the tests' quick policy (the checkpoint at --checkpoint,
as tools/plan_snapshot.py keeps it): three seeded plans, and on each every controller but the online ones
(each solves an optimisation per apex: minutes) on both plants, run twice: in the request (execute_plan) and
as an `execute` job run to its end here (the CLI's way of running a stored job). What is written: each
execution's parameters, summary and every trial's steps; not the times (elapsed_s, solve_ms).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

PAIRS = (((2.0, 1.3), (5.0, 1.3), 1), ((1.5, 1.25), (4.5, 1.4), 2), ((3.0, 1.4), (5.5, 1.3), 3))
CONTROLLERS = ("feedback", "open-loop", "replan")
TIMES = {"elapsed_s", "solve_ms_median", "solve_ms_p99"}


def _run_job():
    try:
        from service.runner.drivers import run_job
    except ImportError:  # before the runner package
        from service.usecases.jobs import run_job
    return run_job


def _without_times(view) -> dict:
    out = {"parameters": view.parameters, "summary": view.summary.model_dump(mode="json", exclude=TIMES),
           "trials": [t.model_dump(mode="json") for t in view.trials]}
    for trial in out["trials"]:
        for step in trial.get("records") or []:
            step.pop("solve_ms", None)
    return out


def snapshot(checkpoint: Path, trials: int) -> dict:
    from service.settings import Settings
    from service.usecases import executions, plans
    from service.usecases.context import open_context
    from tests.fitted import add_fitted
    from tests.helpers import store_paper_table
    from tools.plan_snapshot import policy_at

    policy_at(checkpoint)  # fitted and written first if absent
    folder = Path(tempfile.mkdtemp(prefix="execution-snapshot-"))
    ctx = open_context(Settings(database_url=f"sqlite:///{folder / 'h.db'}", checkpoint_dir=str(folder / "ck"),
                                run_jobs=False), migrate=True)
    try:
        store_paper_table(ctx.store)
        add_fitted(ctx.store, checkpoint.read_bytes())
        out = {}
        for start, goal, seed in PAIRS:
            plan = plans.make_plan(ctx, plans.plan_request(start=start, goal=goal, seed=seed, planner="rrt-robust"))
            if not plan.found:
                out[f"{start}->{goal}"] = plan.status
                continue
            for controller in CONTROLLERS:
                for plant in ("fast", "reference"):
                    req = executions.ExecutionRequest(trials=trials, push_sigma=0.3, plant=plant, seed=seed,
                                                      controller=controller)
                    ctx.settings.sync_execution_steps = 10**9
                    here = executions.request_execution(ctx, plan.id, req)
                    ctx.settings.sync_execution_steps = 0
                    job = executions.request_execution(ctx, plan.id, req)
                    _run_job()(ctx, job.id)
                    stored = executions.get_execution(ctx, ctx.store.jobs.require(job.id).result["execution_id"])
                    out[f"{start}->{goal} {controller} {plant}"] = {"request": _without_times(here),
                                                                     "job": _without_times(stored)}
        return out
    finally:
        ctx.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, required=True, help="the quick policy's checkpoint (written if absent)")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--trials", type=int, default=5)
    args = ap.parse_args(argv)
    snap = snapshot(args.checkpoint, args.trials)
    args.out.write_text(json.dumps(snap, sort_keys=True, indent=1) + "\n")
    same = sum(isinstance(v, dict) and v["request"] == v["job"] for v in snap.values())
    print(json.dumps({"executions": len(snap), "job equals request": same}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
