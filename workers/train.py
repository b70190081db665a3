"""The training job: the optimisation table -> a policy u = f(x_i, x_k) -> checkpoint + validation.

The loss weights the control error by its effect on the next apex state: with J = dx_k+1/du
at the optimal control (central differences of the fast model), x*_k+1 + J (u - u*) is the
linearised next state, and its distance from the fixed point in the Lyapunov metric S is the
V(x_k+1) the control would cause. theta errors matter ~10x more per unit than P errors, and
this says by how much. A plain MSE term keeps the fit near u* (where the linearisation holds,
and in the direction J cannot see).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from db.errors import StoreError
from db import PAPER_ROBOT_ID
from db.records import JobKind
from db.store import Store, params_key
from workers.jobspec import TrainConfig, TrainJobSpec, stored_robot
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov, apex_map
from workers.model.robot import PAPER, Robot, force_unit, paper_point_on
from workers.fit import fit_members, split_meta, split_rows
from workers.jobs import Done, JobDriver
from workers.policy import load_checkpoint, sha256_hex, to_checkpoint
from workers.trajopt import Bounds, OptimiseSettings, SolveStatus
from workers.validate import DEFAULT_VALIDATION_POINTS, policy_controller, validate_controller


@dataclass
class TrainingData:
    x_i: np.ndarray  # (N, 2)
    x_k: np.ndarray  # (N, 2)
    u: np.ndarray  # (N, 3)
    x_next: np.ndarray  # (N, 2): x_k+1 under u
    job_ids: list[int]
    bounds: Bounds
    lyapunov: OrbitalLyapunov
    params: HopperParams = field(default_factory=HopperParams)

    def __len__(self) -> int:
        return len(self.u)

    def sample(self, n: int, seed: int) -> "TrainingData":
        """n of the rows, drawn uniformly without replacement (seeded); all of them when there are fewer."""
        if len(self) <= n:
            return self
        idx = np.sort(np.random.default_rng(seed).choice(len(self), size=n, replace=False))
        return replace(self, x_i=self.x_i[idx], x_k=self.x_k[idx], u=self.u[idx], x_next=self.x_next[idx])


def load_training_rows(store: Store, job_ids: list[int] | None = None, params: HopperParams = DEFAULT_PARAMS,
                       include_fixed_points: bool = False, robot_id: int = PAPER_ROBOT_ID) -> TrainingData:
    """The feasible rows of the given optimisation jobs of the robot `robot_id` (default: every job of that robot
    made with `params`); a job of another robot is refused (a policy is one machine's)."""
    if job_ids:
        jobs = [store.jobs.require(j) for j in job_ids]
        others = [j.id for j in jobs if j.robot_id != robot_id]
        if others:
            raise StoreError(f"jobs {others} belong to another robot than the training's (robot id {robot_id})")
    else:
        key = params_key(params.as_dict())
        jobs = [j for j in store.jobs.list(kind=JobKind.OPTIMISE, limit=10_000, robot_id=robot_id)
                if params_key(j.parameters["settings"]["params"]) == key]
    jobs = [j for j in jobs if j.kind == JobKind.OPTIMISE]
    if not jobs:
        raise StoreError("no optimisation job to train on: run `hopper optimise` first")
    settings = [OptimiseSettings.from_dict(j.parameters["settings"]) for j in jobs]
    if len({(s.lyapunov.s1, s.lyapunov.s2) for s in settings}) > 1:
        raise StoreError("the jobs use different Lyapunov shapes S; train on one kind at a time (--job)")
    b = settings[0].bounds
    bounds = Bounds(theta=(min(s.bounds.theta[0] for s in settings), max(s.bounds.theta[1] for s in settings)),
                    p_c=(min(s.bounds.p_c[0] for s in settings), max(s.bounds.p_c[1] for s in settings)),
                    p_r=(min(s.bounds.p_r[0] for s in settings), max(s.bounds.p_r[1] for s in settings))) if b else b
    rows = []
    for j in jobs:
        rows += [r for r in store.samples.export(job_id=j.id, feasible=True)
                 if include_fixed_points or r.status != SolveStatus.FIXED_POINT.value]
    if not rows:
        raise StoreError(f"jobs {[j.id for j in jobs]} have no feasible rows")
    x_i = np.array([[r.fixed_xdot, r.fixed_y] for r in rows])
    x_k = np.array([[r.xdot, r.y] for r in rows])
    u = np.array([[r.theta, r.p_c, r.p_r] for r in rows])
    x_next = np.array([[r.next_xdot, r.next_y] for r in rows])
    return TrainingData(x_i, x_k, u, x_next, sorted(j.id for j in jobs), bounds, settings[0].lyapunov, settings[0].params)


def control_sensitivity(x_k: np.ndarray, u: np.ndarray, params: HopperParams, bounds: Bounds) -> np.ndarray:
    """J = d x_k+1 / d u (N, 2, 3) by central differences of the fast model (one-sided at bounds)."""
    n = len(u)
    h = np.array([1e-5, 1e-5 * force_unit(params), 1e-5 * force_unit(params)])  # the robot's units: a similar J
    lo = np.array([bounds.theta[0], bounds.p_c[0], bounds.p_r[0]])
    hi = np.array([bounds.theta[1], bounds.p_c[1], bounds.p_r[1]])
    J = np.zeros((n, 2, 3))
    for j in range(3):
        up, dn = u.copy(), u.copy()
        up[:, j] = np.minimum(u[:, j] + h[j], hi[j])
        dn[:, j] = np.maximum(u[:, j] - h[j], lo[j])
        bp, bm = apex_map(x_k, up, params), apex_map(x_k, dn, params)
        d = (up[:, j] - dn[:, j])[:, None]
        ok = (bp.ok & bm.ok)[:, None]
        J[:, :, j] = np.where(ok, (bp.next_states - bm.next_states) / d, 0.0)
    return J


def fit_policy(data: TrainingData, config: TrainConfig) -> tuple[dict[str, np.ndarray], dict, list[float]]:
    """Fit the ensemble (members seeded config.seed, seed + 1, ...; workers/fit.py) on a seeded split of the
    rows; returns (tensors, meta, loss history of the first member)."""
    import torch

    torch.use_deterministic_algorithms(True)
    mean, std = data.x_i.mean(0), data.x_i.std(0)
    std = np.where(std > 1e-9, std, 1.0)
    s = np.array([data.lyapunov.s1, data.lyapunov.s2])
    lo = np.array([data.bounds.theta[0], data.bounds.p_c[0], data.bounds.p_r[0]])
    hi = np.array([data.bounds.theta[1], data.bounds.p_c[1], data.bounds.p_r[1]])
    feats = np.concatenate([(data.x_i - mean) / std, (data.x_k - data.x_i) / s], axis=1)
    J = control_sensitivity(data.x_k, data.u, data.params, data.bounds)
    W = np.einsum("ab,nbc->nac", np.diag(1.0 / s), J) * (hi - lo)  # error per unit of normalised control
    # Where the optimal control sends x_k, in the metric S, relative to the fixed point.
    arrays = (feats, (data.u - lo) / (hi - lo), W, (data.x_next - data.x_i) / s)
    small = len(data) <= config.full_batch_max_rows  # fitted as before mini-batches, on every row
    train_idx, held_idx = split_rows(len(data), 0.0 if small else config.held_out, config.seed)
    part = lambda idx: tuple(torch.tensor(a[idx], dtype=torch.float64) for a in arrays)
    sizes = [4, *config.hidden, 3]
    refit = len(held_idx) and len(data) <= config.refit_max_rows  # small: fitted again on every row
    every = part(np.arange(len(data))) if refit or small else None
    fits = fit_members(config, sizes, part(train_idx), part(held_idx), every if refit else None,
                       every if small else None)
    tensors = {f"members.{m}.{k}": v for m, (member, _, _) in enumerate(fits) for k, v in member.items()}
    meta = {
        "architecture": {"kind": "mlp ensemble", "sizes": sizes, "activation": config.activation,
                         "n_layers": len(sizes) - 1, "n_members": config.ensemble,
                         "output": "sigmoid onto bounds, averaged over the members"},
        "normalisation": {"feature_mean": mean.tolist(), "feature_std": std.tolist(), "s": s.tolist()},
        "bounds": {"lo": lo.tolist(), "hi": hi.tolist()},
        "member_final_losses": [h[-1] for _, h, _ in fits],
        "fit": {"split": split_meta(held_idx, len(data), 0.0 if small else config.held_out, config.seed),
                "members": [info for _, _, info in fits]},
    }
    return tensors, meta, fits[0][1]


def held_out_loss(members: list[dict]) -> float | None:
    """The members' mean loss on the held-out rows (None: no split)."""
    v = [m["held_out_loss"] for m in members if m.get("held_out_loss") is not None]
    return float(np.mean(v)) if v else None


def baseline_loss(data: TrainingData) -> float:
    """The loss of predicting the mean control everywhere: what a fit must beat."""
    lo = np.array([data.bounds.theta[0], data.bounds.p_c[0], data.bounds.p_r[0]])
    hi = np.array([data.bounds.theta[1], data.bounds.p_c[1], data.bounds.p_r[1]])
    T = (data.u - lo) / (hi - lo)
    d = T.mean(0) - T
    return float((d ** 2).sum(1).mean())


@dataclass(frozen=True)
class TrainOutcome:
    policy_id: int
    sha256: str
    path: str
    n_rows: int
    job_ids: list[int]
    train_seconds: float
    loss: dict
    validation: list[dict]
    funnels_job_id: int | None = None  # the job verifying its funnels, queued when training ends (runner rule)


def validation_points_for(config: TrainConfig, robot: Robot) -> tuple[tuple[float, float], ...]:
    """Where a policy is validated: the config's points; its defaults (the paper's) mapped onto another robot."""
    if robot == PAPER or tuple(config.validation_points) != tuple(DEFAULT_VALIDATION_POINTS):
        return tuple(config.validation_points)
    return tuple(paper_point_on(x, robot) for x in config.validation_points)


def train_policy(store: Store, *, job_ids: list[int] | None = None, config: TrainConfig = TrainConfig(),
                 checkpoint_dir: str | Path = "checkpoints", train_job_id: int | None = None,
                 log=lambda msg: None, robot_id: int = PAPER_ROBOT_ID) -> TrainOutcome:
    """Train on the robot's rows, validate, write the checkpoint file and the `policies` row (the robot's)."""
    t0 = time.perf_counter()
    robot = stored_robot(store, robot_id)
    table = load_training_rows(store, job_ids, params=robot.params, include_fixed_points=config.include_fixed_points,
                               robot_id=robot_id)
    data = table.sample(config.max_rows, config.seed) if config.max_rows else table
    of = f" (a seeded sample of the {len(table)})" if len(data) < len(table) else ""
    log(f"training on {len(data)} feasible rows{of} of jobs {data.job_ids} ({100 * config.held_out:g} % held out, "
        f"batches of {config.batch_size}, at most {config.epochs} epochs, seed {config.seed})")
    tensors, meta, history = fit_policy(data, config)
    train_seconds = time.perf_counter() - t0
    meta.update({
        # the table's fixed points: where the policy is trained (a planner reports its funnels outside their hull)
        "trained_on": {"job_ids": data.job_ids, "n_rows": len(data), "table_rows": len(table),
                       "fixed_points": sorted({(float(a), float(b)) for a, b in table.x_i})},
        "model_params": data.params.as_dict(),
        "lyapunov": data.lyapunov.as_dict(),
        "config": config.as_dict(),
        "loss": {"final": float(np.mean(meta["member_final_losses"])), "first": history[0],
                 "held_out": held_out_loss(meta["fit"]["members"]),
                 "mse_of_mean": baseline_loss(data)},
        "train_seconds": train_seconds,
        "created_at": datetime.now(timezone.utc).isoformat(),
    })
    policy = load_checkpoint(to_checkpoint(tensors, meta))
    validation = [validate_controller(policy_controller(policy), fp, lyapunov=data.lyapunov, params=data.params,
                                      robot=robot)
                  .as_dict() for fp in validation_points_for(config, robot)]
    meta["validation"] = validation
    blob = to_checkpoint(tensors, meta)
    digest = sha256_hex(blob)
    pid = store.policies.add(checkpoint=blob, sha256=digest, meta=meta, n_rows=len(data), trained_on=data.job_ids,
                           train_job_id=train_job_id, robot_id=robot_id)
    folder = Path(checkpoint_dir)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"policy-{pid:04d}.safetensors"
    path.write_bytes(blob)
    path.with_suffix(".sha256").write_text(f"{digest}  {path.name}\n")
    store.policies.set_path(pid, str(path))
    return TrainOutcome(policy_id=pid, sha256=digest, path=str(path), n_rows=len(data), job_ids=data.job_ids,
                        train_seconds=train_seconds, loss=meta["loss"], validation=validation)


class TrainDriver(JobDriver):
    """A `train` job recorded in the store (its parameters are a TrainJobSpec); start, Ctrl-C, failure and
    finish: workers/jobs.py. What follows a training (its funnels job) is the runner's rule."""

    kind = JobKind.TRAIN
    noun = "a training job"
    interrupted = "interrupted"  # a training job does not resume: it is trained again
    kept = "its policy is kept"

    def __init__(self, store: Store, job_id: int, *, log=lambda msg: None):
        super().__init__(store, job_id)
        self.log = log

    def decode(self, job) -> TrainJobSpec:
        return TrainJobSpec.from_dict(job.parameters)

    def work(self) -> Done:
        spec = self.spec
        out = train_policy(self.store, job_ids=spec.job_ids or None, config=spec.config,
                           checkpoint_dir=spec.checkpoint_dir, train_job_id=self.job_id, log=self.log,
                           robot_id=self.job.robot_id)  # the job's robot: its rows only, its policy
        return Done(out, {"policy_id": out.policy_id, "sha256": out.sha256,  # the file's path: in policies
                          "n_rows": out.n_rows, "job_ids": out.job_ids, "train_seconds": out.train_seconds,
                          "funnels_job_id": out.funnels_job_id}, {"n_total": 1, "n_done": 1})


def run_train_job(store: Store, job_id: int, *, log=lambda msg: None) -> TrainOutcome:
    """Run a `train` job recorded in the store (no funnels job follows: that is the runner's rule)."""
    return TrainDriver(store, job_id, log=log).run()
