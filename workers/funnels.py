"""Regions of attraction verified for the controller in use (the paper's Sec. VII lists as a limit
that the assumed regions V <= c are not guaranteed: actuator limits, the fit's error).

For a fixed point x_i: n states uniform (by area) in the ellipse V(x; x_i) <= c, seeded; the
controller's control at each; one step simulated as the reference path (solve_ivp, not the fast
model the policy was trained against) would; the condition `funnel_condition` checked there. By default
(method "hybrid", workers/funnel_steps.py) every state is stepped on the fast path and the reference path
re-simulates exactly the states whose outcome the fast path's measured error could change, so every outcome,
and with them c*, is the all-reference verification's (method "reference", still selectable). The verified
level c* is the largest level L <= c such that, of the samples with V <= L, the one-sided
Clopper-Pearson lower bound (at `confidence`) on the share meeting the condition is at least `target`.
Samples uniform in V <= c are uniform in every V <= L, so each level's bound is a bound on that level's
share; the largest such level is picked after looking, so the bound is one per level, not one for all
levels at once.

The condition is the decay of Eq. 7, V(x_k+1) <= (1 - alpha) V(x_k), outside a floor V_k <= v_floor,
and inside it that the step stays there (V(x_k+1) <= v_floor). Eq. 7 itself cannot hold near x_i for any
fitted policy: a fit's error leaves V(x_k+1) at a floor of its own (measured 2e-4-4e-3 for the dense
policy), while Eq. 7 asks 0.1 V_k of it, so every nested set V <= L, which all hold the centre, failed
(c* = 0 on all 40 fixed points of the dense table). The floor is the goal region's V <= 0.1 (GOAL_V,
the paper's "until V < 0.1"): a plan ends as soon as it is inside it, so inside it only staying matters.
`share_strict` reports Eq. 7 without the floor beside it.

The job's spec and its submission are here; its driver (workers/funnels_job.py) fans the fixed points out
on Ray, one task each, and writes each result as it comes (an upsert per point), so a resumed job does
only the points not yet stored.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from db.records import FunnelLevel, JobKind
from db.store import Store
from workers.control_laws import FUNNEL_LAWS, LAWS
from workers.funnel_steps import DEFAULT_FUNNEL_METHOD, FUNNEL_METHODS, FunnelStep, funnel_step
from workers.jobspec import DEFAULT_FUNNEL_SAMPLES  # a request's default, held by the job's spec
from workers.model import HopperParams, OrbitalLyapunov
from workers.model.robot import PAPER, Robot

#: The control laws (workers/control_laws.py) a funnel is verified for: those that do not learn from a trial.
FUNNEL_CONTROLLERS = FUNNEL_LAWS
DEFAULT_CONFIDENCE = 0.95
DEFAULT_TARGET = 0.99
#: The level the online controller's funnel is sampled in: above the assumed c = 1, since the
#: online solve is not bound to the states the policy was trained on (its c* may exceed c).
ONLINE_SAMPLE_LEVEL = 4.0
#: Below this V_k a step need only stay below it (module docstring): the goal region's level.
DEFAULT_V_FLOOR = 0.1
#: Failing states kept with a result, for the figure (the first this many, in sample order).
MAX_FAILURES_KEPT = 2000

Controller = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (x_i (N,2), x_k (N,2)) -> u (N,3): a law's batch


def clopper_pearson_lower(k, n, confidence: float = DEFAULT_CONFIDENCE) -> np.ndarray:
    """One-sided Clopper-Pearson lower bound on a success probability from k successes in n trials:
    the (1 - confidence) quantile of Beta(k, n - k + 1); 0 where k = 0."""
    from scipy.stats import beta

    k, n = np.asarray(k, dtype=float), np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        lower = beta.ppf(1.0 - confidence, np.maximum(k, 1e-300), n - k + 1.0)
    return np.where(k > 0, lower, 0.0)


def funnel_condition(v_k, v_next, lyapunov: OrbitalLyapunov, v_floor: float = DEFAULT_V_FLOOR) -> np.ndarray:
    """Eq. 7's decay outside the floor, staying inside it: V_k+1 <= (1 - alpha) V_k where V_k > v_floor,
    else V_k+1 <= v_floor. NaN (a failed step) never holds."""
    v_k, v_next = np.asarray(v_k, dtype=float), np.asarray(v_next, dtype=float)
    return np.where(v_k > v_floor, lyapunov.decay_holds(v_next, v_k), v_next <= v_floor)


def verified_level(v_k: np.ndarray, met: np.ndarray, *, confidence: float = DEFAULT_CONFIDENCE,
                   target: float = DEFAULT_TARGET) -> tuple[float, int, int, float]:
    """(c*, samples within c*, of them meeting the condition, their lower bound): the largest sampled
    level whose nested set of samples has a lower bound >= target; (0, 0, 0, 0) when none has."""
    order = np.argsort(v_k, kind="stable")
    v_sorted, met_sorted = np.asarray(v_k)[order], np.asarray(met, dtype=bool)[order]
    n_in = np.arange(1, len(v_sorted) + 1)
    k_in = np.cumsum(met_sorted)
    # a level includes every sample of equal V: only the last of a run of ties is a candidate
    last_of_tie = np.append(v_sorted[1:] != v_sorted[:-1], True)
    bound = clopper_pearson_lower(k_in, n_in, confidence)
    ok = np.where((bound >= target) & last_of_tie)[0]
    if not len(ok):
        return 0.0, 0, 0, 0.0
    i = int(ok[-1])
    return float(v_sorted[i]), int(n_in[i]), int(k_in[i]), float(bound[i])


@dataclass(frozen=True)
class FunnelResult(FunnelLevel):
    """A funnel verified here, with the time it took and the states stepped on the reference path (not stored)."""

    seconds: float = 0.0
    n_reference: int = 0

    def as_dict(self) -> dict:
        return asdict(self)


def funnel_samples(fixed_point, c: float, n: int, seed: int, lyapunov: OrbitalLyapunov) -> np.ndarray:
    """n states uniform by area in V(x; x_i) <= c, from the seed and nothing else."""
    from workers.model.lyapunov import random_initial_conditions

    return random_initial_conditions(fixed_point, n, seed, lyapunov.s1, lyapunov.s2, c).states


def verify_funnel(controller: Controller, fixed_point, *, name: str = "policy", c: float | None = None,
                  n: int = DEFAULT_FUNNEL_SAMPLES, seed: int = 0, confidence: float = DEFAULT_CONFIDENCE,
                  target: float = DEFAULT_TARGET, lyapunov: OrbitalLyapunov | None = None,
                  params: HopperParams | None = None, method: str = DEFAULT_FUNNEL_METHOD,
                  v_floor: float = DEFAULT_V_FLOOR, robot: Robot = PAPER) -> FunnelResult:
    """c* of `controller` on `fixed_point` (module docstring). c defaults to the assumed level lyapunov.c;
    lyapunov and params to the robot's (the paper's hopper by default); the steps at the robot's own step size.
    method: the path the states are stepped on (workers/funnel_steps.py: hybrid, reference or fast)."""
    t0 = time.perf_counter()
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    params = robot.params if params is None else params
    c = float(lyapunov.c if c is None else c)
    if n < 1 or not c > 0:
        raise ValueError(f"a funnel needs n >= 1 samples and a level c > 0 (got n = {n}, c = {c})")
    x_i = np.asarray(fixed_point, dtype=float)
    x = funnel_samples(x_i, c, n, seed, lyapunov)
    v_k = lyapunov.value(x, x_i)
    u = np.asarray(controller(np.tile(x_i, (len(x), 1)), x), dtype=float)
    step = funnel_step(x, u, x_i, v_k, lyapunov, params, method=method, v_floor=v_floor)
    return funnel_level(step, x, x_i, v_k, lyapunov, name=name, c=c, seed=seed, confidence=confidence, target=target,
                        method=method, v_floor=v_floor, seconds=time.perf_counter() - t0)


def funnel_level(step: FunnelStep, x, x_i, v_k, lyapunov: OrbitalLyapunov, *, name: str, c: float, seed: int,
                 confidence: float, target: float, method: str, v_floor: float, seconds: float = 0.0) -> FunnelResult:
    """The result of a funnel's stepped states x (V_k about x_i, the step's V_k+1): the condition, c* and
    the evidence (verify_funnel's second half)."""
    v_next = step.v_next
    met = step.ok & funnel_condition(v_k, v_next, lyapunov, v_floor)
    strict = step.ok & lyapunov.decay_holds(v_next, v_k)
    c_star, n_within, n_met, bound = verified_level(v_k, met, confidence=confidence, target=target)
    bad = np.where(~met)[0][:MAX_FAILURES_KEPT]
    failures = [[float(x[j, 0]), float(x[j, 1]), float(v_k[j]), None if np.isnan(v_next[j]) else float(v_next[j])]
                for j in bad]
    return FunnelResult(controller=name, fixed_xdot=float(x_i[0]), fixed_y=float(x_i[1]), c=float(c), c_star=c_star,
                        n=len(x), n_within=n_within, n_met_within=n_met, lower_bound=bound,
                        share_met=float(met.mean()), share_strict=float(strict.mean()), v_floor=float(v_floor),
                        seed=int(seed), alpha=float(lyapunov.alpha), confidence=float(confidence),
                        target=float(target), method=method, failures=failures, seconds=seconds,
                        n_reference=step.n_reference)


# --------------------------------------------------------------------------- the job
@dataclass
class FunnelsJobSpec:
    """What a funnels job computes; stored as the job's parameters."""

    policy_id: int
    fixed_points: list[tuple[float, float]]
    controller: str = "policy"
    n: int = DEFAULT_FUNNEL_SAMPLES
    seed: int = 0
    c: float | None = None  # default: the assumed c for the policy, ONLINE_SAMPLE_LEVEL for online
    confidence: float = DEFAULT_CONFIDENCE
    target: float = DEFAULT_TARGET
    method: str = DEFAULT_FUNNEL_METHOD
    v_floor: float = DEFAULT_V_FLOOR

    def __post_init__(self) -> None:
        self.fixed_points = [(float(a), float(b)) for a, b in self.fixed_points]
        if self.controller not in FUNNEL_CONTROLLERS:
            raise ValueError(f"unknown funnel controller {self.controller!r}; choose one of "
                             f"{', '.join(FUNNEL_CONTROLLERS)}")
        if not self.fixed_points:
            raise ValueError("a funnels job needs at least one fixed point")
        if self.n < 300:
            # below 299 samples even all of them meeting the condition bounds the share under 0.99 at 95 %
            raise ValueError(f"a funnel needs n >= 300 samples (got {self.n})")
        if self.c is not None and not self.c > 0:
            raise ValueError(f"the sampled level c must be > 0 (got {self.c})")
        if not (0 < self.confidence < 1 and 0 < self.target < 1):
            raise ValueError("confidence and target lie in (0, 1)")
        if self.method not in FUNNEL_METHODS:
            raise ValueError(f"unknown funnel method {self.method!r} (one of {', '.join(FUNNEL_METHODS)})")

    @property
    def level(self) -> float | None:
        return ONLINE_SAMPLE_LEVEL if self.c is None and LAWS[self.controller].solves else self.c

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "FunnelsJobSpec":
        d = dict(d)
        d["fixed_points"] = [tuple(p) for p in d["fixed_points"]]
        return cls(**d)


def policy_fixed_points(store: Store, policy_id: int) -> list[tuple[float, float]]:
    """Every fixed point of the table the policy was trained on (all of the store's, if it does not say)."""
    policy = store.policies.get(policy_id, with_checkpoint=False)
    if policy is None:
        raise ValueError(f"policy {policy_id} does not exist")
    points: dict[tuple[float, float], None] = {}
    for job_id in policy.trained_on or [None]:
        for fp in store.fixed_points.list(job_id=job_id):
            points[(fp.xdot, fp.y)] = None
    return sorted(points)


def submit_funnels_job(store: Store, policy_id: int, *, controller: str = "policy", fixed_points=None,
                       provenance: dict | None = None, **options) -> int:
    """Queue the verification of a policy's funnels (every fixed point of its table unless told)."""
    spec = FunnelsJobSpec(policy_id=policy_id, controller=controller,
                          fixed_points=list(fixed_points) if fixed_points else policy_fixed_points(store, policy_id),
                          **options)
    policy = store.policies.get(policy_id, with_checkpoint=False)
    if policy is None:
        raise ValueError(f"policy {policy_id} does not exist")
    job = store.jobs.create(kind=JobKind.FUNNELS, parameters=spec.as_dict(), n_total=len(spec.fixed_points),
                            provenance=provenance, robot_id=policy.robot_id)  # the policy's robot (issue 31)
    return job.id
