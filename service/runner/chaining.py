"""What the runner does when a job's work ends, before the job completes: the chaining rules.

One rule per kind at most, looked up by the runner (service.runner.drivers.run_stored_job), so a driver
never queues another kind's job itself. Today one rule: a training that asks for it (TrainJobSpec's
verify_funnels, the default) is followed by a funnels job for its new policy, c* on every fixed point of
its table; the training's result and outcome name that job (funnels_job_id).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable

from db.records import JobKind
from workers.jobs import Done, JobDriver


def funnels_after_training(driver: JobDriver, done: Done, log: Callable[[str], None]) -> Done:
    """Queue the funnels job of the policy the training made (when its spec asks for one)."""
    from workers.funnels import submit_funnels_job

    spec = driver.spec
    if not spec.verify_funnels:
        return done
    options = {} if spec.funnel_samples is None else {"n": spec.funnel_samples}
    if spec.funnel_method is not None:
        options["method"] = spec.funnel_method
    policy_id = done.outcome.policy_id
    funnels_job_id = submit_funnels_job(driver.store, policy_id, provenance=driver.job.provenance, **options)
    log(f"queued job {funnels_job_id}: the funnels of policy {policy_id} (c* per fixed point)")
    return Done(replace(done.outcome, funnels_job_id=funnels_job_id), {**done.result, "funnels_job_id": funnels_job_id},
                done.fields)


#: kind -> rule(driver, done, log) -> the Done the job completes with
RULES: dict[JobKind, Callable[[JobDriver, Done, Callable[[str], None]], Done]] = {
    JobKind.TRAIN: funnels_after_training,
}
