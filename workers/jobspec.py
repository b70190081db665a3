"""What a job computes, as plain data: the parameters that the CLI and the REST API accept and
the store keeps with each job. The service validates requests with these classes without
importing the fan-out or the training code.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from workers.model import OrbitalLyapunov
from workers.model.lyapunov import InitialConditions
from workers.model.robot import PAPER, Robot, paper_point_on
from workers.reference_data import PAPER_FIXED_POINTS, PAPER_GRID
from workers.sampler import GridSampler, Sampler, evenly_spaced_levels, read_sampler
from workers.trajopt import Bounds, OptimiseSettings

# A job's defaults and bounds, in one place: the CLI's flags, the REST requests and the specs below
# all take these (the solver's own defaults unless a job names others).
DEFAULT_ALPHA = OrbitalLyapunov().alpha
DEFAULT_THETA_BOUNDS: tuple[float, float] = Bounds().theta
DEFAULT_MAX_FORCE = Bounds().p_c[1]
MAX_FORCE_LIMIT = 1e6  # N: the largest bound a job may ask for
#: A foot angle bound must lie strictly inside (-THETA_LIMIT, THETA_LIMIT) rad (a leg below the horizontal).
THETA_LIMIT = 1.57
DEFAULT_GRADIENTS = "exact"
#: How a chunk's initial conditions are solved (workers/trajopt/problem.SOLVERS): "legacy" is the code before warm
#: starts, kept selectable so that a bench can run today's pipeline beside the new one.
DEFAULT_SOLVER = OptimiseSettings().solver
DEFAULT_CHUNK_SIZE = 35
MAX_CHUNK_SIZE = 10_000
#: The fixed points a training validates its policy on (workers/validate.py).
DEFAULT_VALIDATION_POINTS = ((3.5, 1.3), (2.0, 1.7), (7.0, 1.3))
#: The paths a funnel's states may be stepped on, and the default (workers/funnel_steps.py), and the states a
#: funnels job samples per fixed point (workers/funnels.py): here, so that a request's checks do not load the model.
FUNNEL_METHODS = ("hybrid", "reference", "fast")
DEFAULT_FUNNEL_METHOD = "hybrid"
DEFAULT_FUNNEL_SAMPLES = 2000


@dataclass
class OptimiseJobSpec:
    """What an optimisation job computes; stored as the job's parameters. `sampler` may be given as its stored
    form (a dict, old or new: workers/sampler.read_sampler); it is typed from then on."""

    fixed_points: list[tuple[float, float]]
    sampler: Sampler | dict | None = None  # None: the paper's grid
    settings: dict = field(default_factory=lambda: OptimiseSettings().as_dict())
    chunk_size: int = DEFAULT_CHUNK_SIZE

    def __post_init__(self) -> None:
        self.fixed_points = [(float(a), float(b)) for a, b in self.fixed_points]
        if not self.fixed_points:
            raise ValueError("an optimisation job needs at least one fixed point")
        for xd, y in self.fixed_points:
            if not (math.isfinite(xd) and math.isfinite(y)):
                raise ValueError(f"fixed point ({xd}, {y}) is not finite")
        c = self.optimise_settings.lyapunov.c  # validates alpha, bounds, model parameters
        if self.sampler is None:
            self.sampler = GridSampler(evenly_spaced_levels(PAPER_GRID[0], c), PAPER_GRID[1])
        elif isinstance(self.sampler, dict):
            self.sampler = read_sampler(self.sampler, c)
        self.sampler.check(c)

    def as_dict(self) -> dict:
        return {"fixed_points": [list(p) for p in self.fixed_points], "sampler": self.sampler.as_dict(),
                "settings": self.settings, "chunk_size": self.chunk_size}

    @classmethod
    def from_dict(cls, d: dict) -> "OptimiseJobSpec":
        return cls(fixed_points=[tuple(p) for p in d["fixed_points"]], sampler=dict(d["sampler"]),
                   settings=dict(d["settings"]), chunk_size=int(d.get("chunk_size", DEFAULT_CHUNK_SIZE)))

    @property
    def optimise_settings(self) -> OptimiseSettings:
        return OptimiseSettings.from_dict(self.settings)

    def initial_conditions(self, fixed_point) -> InitialConditions:
        index = self.fixed_points.index(tuple(fixed_point))
        return self.sampler.initial_conditions(self.optimise_settings.lyapunov, fixed_point, index)

    @property
    def n_total(self) -> int:
        return len(self.fixed_points) * self.sampler.count


def stored_robot(store, robot_id: int) -> Robot:
    """The robot of a row id in the store (db.records.RobotRecord's spec); the paper's hopper for PAPER_ROBOT_ID."""
    from db import PAPER_ROBOT_ID

    if robot_id == PAPER_ROBOT_ID:
        return PAPER
    rec = store.robots.get_id(robot_id)
    if rec is None:
        raise ValueError(f"no robot with id {robot_id}")
    return Robot.from_dict(rec.spec)


def default_fixed_points(robot: Robot = PAPER) -> list[tuple[float, float]]:
    """The paper's 7 fixed points on `robot`: themselves on the paper's hopper, else mapped at the same Froude
    number and relative height, kept inside its box (workers.model.robot.paper_point_on)."""
    if robot == PAPER:
        return list(PAPER_FIXED_POINTS)
    return [paper_point_on(x, robot) for x in PAPER_FIXED_POINTS]


def build_optimise_spec(*, sampler: Sampler, paper: bool = False, fixed_points=(), alpha: float = DEFAULT_ALPHA,
                        max_force: float | None = None, theta_bounds: tuple[float, float] | None = None,
                        gradients: str = DEFAULT_GRADIENTS, chunk_size: int = DEFAULT_CHUNK_SIZE,
                        robot: Robot = PAPER, solver: str = DEFAULT_SOLVER) -> OptimiseJobSpec:
    """The job a user asks for with `hopper optimise` or POST /jobs/optimise (ValueError if malformed), for `robot`:
    its model, ROA axes and actuator limits (max_force and theta_bounds, when given, replace its limits); `paper`: the
    paper's fixed points (default_fixed_points: mapped onto another robot). For the paper's hopper the settings are
    those stored before robots existed, digit for digit."""
    fps = [tuple(map(float, p)) for p in fixed_points]
    if paper:
        fps = default_fixed_points(robot) + fps
    if not fps:
        raise ValueError("give the paper's fixed points or at least one fixed point")
    if chunk_size < 1:
        raise ValueError("chunk_size must be >= 1")
    theta = tuple(theta_bounds) if theta_bounds is not None else tuple(robot.theta)
    # a job may narrow the robot's actuator limits, never widen them: its rows are the robot's (issue 31's trial:
    # a 3 kN robot's table solved with 9 kN)
    if max_force is not None and max_force > max(robot.p_c_max, robot.p_r_max):
        raise ValueError(f"max_force {max_force:g} N exceeds the actuator limit of robot {robot.name!r}, "
                         f"{max(robot.p_c_max, robot.p_r_max):g} N (add a robot with larger limits instead)")
    if not (robot.theta[0] <= theta[0] and theta[1] <= robot.theta[1]):
        raise ValueError(f"theta_bounds [{theta[0]:g}, {theta[1]:g}] rad lie outside the foot-angle limits of robot "
                         f"{robot.name!r}, [{robot.theta[0]:g}, {robot.theta[1]:g}]")
    p_c = (0.0, robot.p_c_max if max_force is None else max_force)
    p_r = (0.0, robot.p_r_max if max_force is None else max_force)
    settings = OptimiseSettings.for_robot(robot, alpha=alpha, bounds=Bounds(theta=theta, p_c=p_c, p_r=p_r),
                                          gradients=gradients, solver=solver)
    return OptimiseJobSpec(fixed_points=list(dict.fromkeys(fps)), sampler=sampler, settings=settings.as_dict(),
                           chunk_size=chunk_size)


@dataclass
class TrainConfig:
    seed: int = 0
    # Mini-batch Adam, at most this many passes over the training rows; early stopping on the held-out
    # rows usually ends it sooner (workers/fit.py), then L-BFGS (on at most lbfgs_max_rows of the rows).
    epochs: int = 1500
    lbfgs_iterations: int = 1000
    hidden: tuple[int, ...] = (64, 64, 64)
    activation: str = "silu"  # extrapolates linearly (tanh saturates: measured worse on (7, 1.3))
    lr: float = 3e-3
    # loss = |S^1/2 (J (u - u*) + pull (x*_k+1 - x_i))|^2 + mse_weight |u - u*|^2 (normalised u):
    # the first term is the linearised V(x_k+1) the control causes; pull > 0 aims inside the
    # decay bound rather than at its edge, where the optimal controls sit.
    pull: float = 0.3
    mse_weight: float = 0.03
    # The V = 0 rows hold the passive cycle's control (theta*, 0, 0); the optimal controls near
    # the fixed point tend to a different, stiffer actuated cycle, so the rows are a jump the
    # fit would smear over its neighbours (measured: V then rises over further steps).
    include_fixed_points: bool = False
    # Members trained from seeds seed, seed + 1, ...; their controls are averaged. Generalising from
    # 7 cycles is seed-sensitive (one network: (2, 1.7) < 0.1 from 84 % to 96 % over seeds 0-2);
    # the average of 3 was measured above every target.
    ensemble: int = 3
    validation_points: tuple[tuple[float, float], ...] = DEFAULT_VALIDATION_POINTS
    # None: every feasible row. N: a seeded uniform sample of N rows (before early stopping, full-batch
    # Adam cost 1.3 s per epoch on 244,227 rows, and the whole box was fitted on 12,000 of them).
    max_rows: int | None = None
    held_out: float = 0.1  # share of the rows held out (seeded split) to stop on and to report
    batch_size: int = 1024
    check_steps: int = 50  # Adam steps between held-out checks (at least an epoch)
    plateau: int = 4  # checks without a new best (by min_improvement, relative) before the rate is halved
    halvings: int = 5  # the fit stops at the next plateau after this many halvings
    min_improvement: float = 1e-3
    # A table of at most this many rows is fitted again on every row, to the length the held-out rows chose
    # (measured on the paper's table: no gain on Fig. 5, twice the time; off).
    refit_max_rows: int = 0
    # A table of at most this many rows is fitted as before mini-batches: full-batch Adam over `epochs` (cosine
    # schedule), L-BFGS, nothing held out. Measured with the held-out fit: the paper's 588 rows lost 8 points of
    # Fig. 5 at (7, 1.3), the dense 3,577 up to 0.9 (below 0.1: 99.1 % against 100 %).
    full_batch_max_rows: int = 5_000
    # L-BFGS takes full-batch steps (hours on all of the whole box): a larger table's polish takes a seeded this many
    # of its training rows, stopped by its whole held-out part.
    lbfgs_max_rows: int = 20_000
    cpus: int | None = None  # threads for the members (None: one per member); the fit is the same

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        """The inverse of as_dict (JSON turned the tuples into lists)."""
        d = dict(d)
        if "hidden" in d:
            d["hidden"] = tuple(int(v) for v in d["hidden"])
        if "validation_points" in d:
            d["validation_points"] = tuple((float(a), float(b)) for a, b in d["validation_points"])
        return cls(**d)


@dataclass
class TrainJobSpec:
    """What a training job computes; stored as the job's parameters."""

    job_ids: list[int] = field(default_factory=list)  # optimisation jobs to train on; empty: all of the model
    config: TrainConfig = field(default_factory=TrainConfig)
    checkpoint_dir: str = "checkpoints"
    # queue a funnels job (workers.funnels) for the new policy: c* on every fixed point of its table
    verify_funnels: bool = True
    funnel_samples: int | None = None  # states per fixed point of that funnels job (None: its default, 2,000)
    funnel_method: str | None = None  # the path its states are stepped on (None: its default, hybrid)

    def as_dict(self) -> dict:
        return {"job_ids": list(self.job_ids), "config": self.config.as_dict(), "checkpoint_dir": self.checkpoint_dir,
                "verify_funnels": self.verify_funnels, "funnel_samples": self.funnel_samples,
                "funnel_method": self.funnel_method}

    @classmethod
    def from_dict(cls, d: dict) -> "TrainJobSpec":
        return cls(job_ids=[int(j) for j in d.get("job_ids", [])], config=TrainConfig.from_dict(d.get("config", {})),
                   checkpoint_dir=str(d.get("checkpoint_dir", "checkpoints")),
                   verify_funnels=bool(d.get("verify_funnels", False)),  # a job from before funnels: none
                   funnel_samples=None if d.get("funnel_samples") is None else int(d["funnel_samples"]),
                   funnel_method=d.get("funnel_method"))
