"""The funnels job's driver: the fixed points of a FunnelsJobSpec (workers/funnels.py) fanned out on Ray,
one task each, each result upserted by the driver as it comes, so a resumed job does only the points not
yet stored for (policy, controller). Start, heartbeat, Ctrl-C, cancel, failure and finish: workers/jobs.py.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from db.records import JobKind
from db.store import Store
from workers.control_laws import make_law
from workers.funnels import FunnelsJobSpec, verify_funnel
from workers.jobs import Done, JobCancelled, JobFailed, Progress, RayDriver
from workers.jobspec import stored_robot
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov


def funnel_task(checkpoint: bytes, sha256: str, policy_id: int, fixed_point, spec: dict,
                robot: dict | None = None) -> dict:
    """Verify one fixed point's funnel for the policy's robot (its Robot.as_dict; the paper's when None: a job queued
    before robots); returns the result, never writes."""
    from workers.model.robot import PAPER, Robot

    from workers.policy import load_checkpoint
    from workers.testhold import fixed_point_key, held_for_tests

    held_for_tests(fixed_point_key(fixed_point))  # a test-only hook (workers/testhold.py)
    s = FunnelsJobSpec.from_dict(spec)
    policy = load_checkpoint(checkpoint, sha256, policy_id=policy_id)
    lyap = OrbitalLyapunov(**policy.meta["lyapunov"]) if "lyapunov" in policy.meta else OrbitalLyapunov()
    params = HopperParams(**policy.meta["model_params"]) if "model_params" in policy.meta else DEFAULT_PARAMS
    machine = PAPER if robot is None else Robot.from_dict(robot)  # its actuator limits (the online law's) and step
    law = make_law(s.controller, policy, lyap, params, robot=machine)
    r = verify_funnel(law.batch, fixed_point, name=s.controller, c=s.level, n=s.n, seed=s.seed,
                      confidence=s.confidence, target=s.target, lyapunov=lyap, params=params, method=s.method,
                      v_floor=s.v_floor, robot=machine)
    return r.as_dict()


@dataclass(frozen=True)
class FunnelsOutcome:
    job_id: int
    policy_id: int
    elapsed: float
    results: list[dict]


def _store_result(store: Store, policy_id: int, job_id: int, result: dict, robot_id: int) -> None:
    """Upsert one fixed point's result; a policy deleted while the job ran is said as such (the row's
    foreign key refuses it), not as the store's integrity error."""
    try:
        store.funnels.upsert(policy_id=policy_id, job_id=job_id, result=result, robot_id=robot_id)
    except Exception:
        if store.policies.get(policy_id, with_checkpoint=False) is None:
            raise JobFailed(f"policy {policy_id} was deleted while the job ran (its funnels went with it); "
                            f"submit a funnels job for another policy") from None
        raise


class FunnelsDriver(RayDriver):
    """Run (or resume) a funnels job: every fixed point not yet stored for (policy, controller)."""

    kind = JobKind.FUNNELS
    noun = "a funnels job"
    kept = "its funnels are kept"

    def __init__(self, store: Store, job_id: int, *, ray_address: str | None = None, num_cpus: int | None = None,
                 on_progress=None, poll_seconds: float = 1.0):
        super().__init__(store, job_id, ray_address=ray_address, num_cpus=num_cpus)
        self.on_progress, self.poll_seconds = on_progress, poll_seconds
        self.t0 = time.perf_counter()

    def decode(self, job) -> FunnelsJobSpec:
        return FunnelsJobSpec.from_dict(job.parameters)

    def start_fields(self) -> dict:
        return {"n_total": len(self.spec.fixed_points)}

    def work(self) -> Done:
        import ray

        store, job_id, spec = self.store, self.job_id, self.spec
        policy = store.policies.get(spec.policy_id, with_checkpoint=True)
        if policy is None:
            raise JobFailed(f"policy {spec.policy_id} does not exist (deleted since the job was queued?)")
        done = store.funnels.done_points(spec.policy_id, spec.controller)
        todo = [fp for fp in spec.fixed_points if fp not in done]
        n_done = len(spec.fixed_points) - len(todo)
        store.jobs.update(job_id, n_done=n_done)
        if todo:
            self.start_ray()
            task = ray.remote(max_retries=3, scheduling_strategy="SPREAD")(funnel_task)
            blob = ray.put(policy.checkpoint)
            robot = stored_robot(store, policy.robot_id).as_dict()
            self.pending = [task.remote(blob, policy.sha256, policy.id, fp, spec.as_dict(), robot) for fp in todo]
        while self.pending:
            ready, self.pending = ray.wait(self.pending, num_returns=1, timeout=self.poll_seconds)
            for out in ray.get(ready):
                _store_result(store, spec.policy_id, job_id, out, policy.robot_id)  # the policy's robot's funnels
                n_done += 1
            if ready:
                store.jobs.update(job_id, n_done=n_done)
                if self.on_progress:
                    self.on_progress(Progress(len(spec.fixed_points), n_done, 0, time.perf_counter() - self.t0))
            if self.cancelled():
                raise JobCancelled(f"job {job_id} was cancelled; its funnels are kept (resume it to finish)")
        elapsed = time.perf_counter() - self.t0
        rows = store.funnels.list(spec.policy_id, controller=spec.controller)
        summary = [{"fixed_point": [r.fixed_xdot, r.fixed_y], "c": r.c, "c_star": r.c_star,
                    "lower_bound": r.lower_bound} for r in rows]
        return Done(FunnelsOutcome(job_id=job_id, policy_id=spec.policy_id, elapsed=elapsed, results=summary),
                    {"policy_id": spec.policy_id, "controller": spec.controller, "elapsed": elapsed, "funnels": summary},
                    {"n_done": len(spec.fixed_points)})


def run_funnels_job(store: Store, job_id: int, **options) -> FunnelsOutcome:
    """Run (or resume) a funnels job (FunnelsDriver's options)."""
    return FunnelsDriver(store, job_id, **options).run()
