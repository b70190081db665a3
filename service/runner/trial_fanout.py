"""An execution's trials fanned out over Ray: chunks of consecutive indices, one Ray task each.

Each trial is seeded by (seed, index) and starts its controller afresh (Executor.trial), so a trial
is the same wherever it runs: the chunks' trials, put back in index order, are the trials of one
process (tests/service/runner/test_execution_fanout.py compares them value for value). A chunk is
pure (it stores nothing), so Ray may retry it freely.
"""

from __future__ import annotations

import math
import time
from typing import Callable

from service.planning.execution import ExecutionSummary, Executor, Trial

#: Chunks per CPU of the cluster: enough that a slow chunk does not leave CPUs idle at the end, and
#: that progress moves in steps of about 1/(CHUNKS_PER_CPU x CPUs) of the trials.
CHUNKS_PER_CPU = 4


def trial_chunk(build: Callable[[], Executor], start: int, stop: int, seed: int) -> list[Trial]:
    """The trials start..stop-1 on an executor of their own (a Ray task's body)."""
    from workers.testhold import held_for_tests, trial_key

    held_for_tests(*(trial_key(i) for i in range(start, stop)))  # a test-only hook (workers/testhold.py)
    executor = build()
    return [executor.trial(i, seed) for i in range(start, stop)]


def chunk_size_for(trials: int, cpus: int) -> int:
    return max(1, math.ceil(trials / (CHUNKS_PER_CPU * max(1, cpus))))


def run_trials(build: Callable[[], Executor], trials: int, seed: int, *, fan_out: bool = False,
               on_trial: Callable[[int], None] | None = None, chunk_size: int | None = None
               ) -> tuple[ExecutionSummary, list[Trial]]:
    """The trials 0..trials-1 and their summary: over Ray's tasks (fan_out; this process connected to
    Ray, as a runner's job task is), else one after another here. on_trial(n_done) is called as
    trials finish (as chunks finish when fanned out); an exception it raises cancels the chunks still
    running and propagates."""
    executor = build()
    if not fan_out:
        return executor.run(trials, seed, on_trial=on_trial)
    import ray

    if not ray.is_initialized():
        raise RuntimeError("fanning trials out needs Ray: run the job in a runner's Ray task, or call ensure_ray first")
    t0 = time.perf_counter()
    size = chunk_size or chunk_size_for(trials, int(ray.cluster_resources().get("CPU", 1)))
    task = ray.remote(max_retries=3)(trial_chunk)
    shared = ray.put(build)  # the policy and plan once in the object store, not once per chunk
    pending = {task.remote(shared, a, min(a + size, trials), seed): a for a in range(0, trials, size)}
    chunks: dict[int, list[Trial]] = {}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                chunks[pending.pop(ref)] = ray.get(ref)
            if on_trial is not None:
                on_trial(sum(len(c) for c in chunks.values()))
    except BaseException:
        for ref in pending:
            ray.cancel(ref)
        raise
    results = [t for a in sorted(chunks) for t in chunks[a]]
    return executor.summary(results, elapsed_s=time.perf_counter() - t0), results
