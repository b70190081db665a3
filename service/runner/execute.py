"""The execute job's driver: a stored plan's trials (service/usecases/executions.py) run to their end and
stored once, keyed by the job.

Its trials run in chunks over Ray's tasks when it runs in a runner's Ray task (fan_out; trial_fanout.py),
else here one after another: the same trials either way (each seeded by (seed, index)). Its progress is
the trials done, written when the first trials finish and then at most every progress_every_s; a cancel
is seen at the next write and stops it (nothing stored). The execution is stored once per job, in the
transaction that completes the job, keyed by the job's id (a unique column, migration 0010): a retry of
the task after the insert (Ray's max_retries, a runner's take-over) stores nothing again. Start, Ctrl-C,
failure and finish: workers/jobs.py.
"""

from __future__ import annotations

import math
import time
from functools import partial

from db.records import JobKind
from db.store import Store
from service.runner.trial_fanout import run_trials
from service.usecases.executions import (ExecutionRequest, execution_row, executor_for, plan_robot, plan_terrain,
                                         replanning_config, stored_plan)
from workers.jobs import Done, JobCancelled, JobDriver


class ExecuteDriver(JobDriver):
    kind = JobKind.EXECUTE
    noun = "an execution"
    kept = "its execution is kept"

    def __init__(self, store: Store, job_id: int, *, fan_out: bool = False, progress_every_s: float = 1.0,
                 chunk_size: int | None = None):
        super().__init__(store, job_id)
        self.fan_out, self.progress_every_s, self.chunk_size = fan_out, progress_every_s, chunk_size
        self.row: dict | None = None

    def decode(self, job) -> ExecutionRequest:
        return ExecutionRequest.model_validate(job.parameters["request"])

    def start_fields(self) -> dict:
        return {"n_done": 0}

    def work(self) -> Done:
        from workers.policy import load_policy

        req = self.spec
        rec, plan = stored_plan(self.store, self.job.parameters["plan_id"])
        policy = load_policy(self.store, rec.policy_id)
        last = [-math.inf]  # the first finished trials are reported at once: a short job shows progress too

        def on_trial(done: int) -> None:
            if time.monotonic() - last[0] >= self.progress_every_s:
                last[0] = time.monotonic()
                if not self.store.jobs.progress(self.job_id, done):
                    raise JobCancelled(f"job {self.job_id} was cancelled after {done} of {req.trials} trials: "
                                       "nothing is stored")

        config = replanning_config(self.store, rec)  # before the trials: the replans' planner, as the plan's
        build = partial(executor_for, policy, config, rec.request or {}, plan, req, robot=plan_robot(self.store, rec),
                        terrain=plan_terrain(self.store, rec))
        summary, trials = run_trials(build, req.trials, req.seed,
                                     fan_out=self.fan_out, on_trial=on_trial, chunk_size=self.chunk_size)
        self.row = execution_row(rec, policy, req, summary, trials)
        return Done(None, {}, {"n_done": req.trials})

    def complete(self, done: Done) -> bool:
        """The execution stored and the job completed in one transaction (its result names the execution)."""
        _, completed = self.store.executions.add_for_job(self.job_id, n_done=done.fields["n_done"], **self.row)
        return completed


def run_execution_job(store: Store, job_id: int, **options) -> None:
    """Drive an `execute` job to its end (ExecuteDriver's options)."""
    return ExecuteDriver(store, job_id, **options).run()
