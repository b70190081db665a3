"""The settings of Eqs. 5-7's solves (OptimiseSettings, its Bounds) and the problem's constants: plain numbers,
loaded without numba and the model's kernels, so that code which only describes a job (its spec, a request's
checks, `hopper optimise` handing it to a runner) does not compile or load them. workers.trajopt.problem
re-exports every name here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from workers.model.lyapunov import OrbitalLyapunov
from workers.model.params import DEFAULT_PARAMS, HopperParams
from workers.model.robot import force_unit, robot_dt


def u_scale(params: HopperParams) -> np.ndarray:
    """u = z * u_scale(params): (1 rad, F, F) with F the robot's force unit (1000 N for the paper)."""
    f = force_unit(params)
    return np.array([1.0, f, f])


#: The paper's u_scale (1 rad, 1 kN, 1 kN).
U_SCALE = u_scale(DEFAULT_PARAMS)
#: objective and constraint assigned where the step fails or does not move forward
PENALTY = 10.0
GRADIENTS = ("exact", "fd")
#: How a chunk's initial conditions are solved (workers/trajopt/solver.py): "neighbour", each after its nearest
#: neighbour, warm started from its solution, SLSQP driven directly; "legacy", the code before it (the chunk in
#: its given order, scipy's `minimize`), kept to compare against (bench/solver.py).
SOLVERS = ("neighbour", "legacy")


def is_penalty(f: float) -> bool:
    """True when an objective value is the failed-step penalty, not a cost of transport (MCOTs
    here are O(1); anything above half the penalty can only come from it)."""
    return f >= 0.5 * PENALTY


@dataclass(frozen=True)
class Bounds:
    # rad. Negative: the foot lands behind the mass, the one way to speed up much in one step
    # (measured on a 7 x 5 whole-box grid: 107 of 2940 initial conditions infeasible with 0, 33 with -0.5).
    theta: tuple[float, float] = (-0.5, 1.0)
    p_c: tuple[float, float] = (0.0, 10000.0)  # N
    p_r: tuple[float, float] = (0.0, 10000.0)  # N

    def __post_init__(self) -> None:
        for name, (lo, hi) in (("theta", self.theta), ("p_c", self.p_c), ("p_r", self.p_r)):
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"{name} bounds must be finite, got ({lo}, {hi})")
            if lo > hi:
                raise ValueError(f"{name} bounds: lo {lo:g} > hi {hi:g}")
        if self.p_c[0] < 0 or self.p_r[0] < 0:
            raise ValueError("the actuator forces P_c, P_r must be >= 0 (the leg pushes, it cannot pull)")
        if not (-math.pi / 2 < self.theta[0] and self.theta[1] < math.pi / 2):
            raise ValueError(f"theta bounds must lie inside (-pi/2, pi/2), got {self.theta}")

    @classmethod
    def for_robot(cls, robot) -> "Bounds":
        """The actuator limits of `robot` (workers.model.robot.Robot)."""
        return cls(theta=tuple(robot.theta), p_c=(0.0, robot.p_c_max), p_r=(0.0, robot.p_r_max))

    @property
    def lo(self) -> np.ndarray:
        return np.array([self.theta[0], self.p_c[0], self.p_r[0]])

    @property
    def hi(self) -> np.ndarray:
        return np.array([self.theta[1], self.p_c[1], self.p_r[1]])

    def scaled(self, scale=U_SCALE) -> list[tuple[float, float]]:
        """The bounds on z = u / scale (the settings' u_scale; default the paper's)."""
        return [(lo / s, hi / s) for (lo, hi), s in zip((self.theta, self.p_c, self.p_r), scale)]

    def clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, self.lo, self.hi)


@dataclass(frozen=True)
class OptimiseSettings:
    """Everything a job's solves depend on; stored with the job."""

    lyapunov: OrbitalLyapunov = field(default_factory=OrbitalLyapunov)
    bounds: Bounds = field(default_factory=Bounds)
    params: HopperParams = DEFAULT_PARAMS
    gradients: str = "exact"  # exact: forward sensitivities; fd: forward differences
    fd_step: float = 1e-6  # forward-difference step in scaled units
    maxiter: int = 200
    ftol: float = 1e-10
    feasibility_tol: float = 1e-9  # slack allowed on the scaled decay constraint
    # the nominal robot's params whose force and time units the solver uses, when `params` is a model of the plant
    # with errors (the online-adaptive law's estimate): its scaling and step stay the robot's. None: params' own.
    units: HopperParams | None = None
    solver: str = "neighbour"  # SOLVERS; a stored job without it (before it) reads as the default

    def __post_init__(self) -> None:
        if self.gradients not in GRADIENTS:
            raise ValueError(f"gradients must be one of {GRADIENTS}, got {self.gradients!r}")
        if self.solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {self.solver!r}")

    def as_dict(self) -> dict:
        d = asdict(self)
        if self.units is None:  # the stored form of a job's settings, as before robots
            del d["units"]
        return d

    def on_model(self, params: HopperParams) -> "OptimiseSettings":
        """These settings on another model of the same robot (its units kept)."""
        return replace(self, params=params, units=self.units or self.params)

    @property
    def u_scale(self) -> np.ndarray:
        """u = z * u_scale: the scaling of the decision variable in the robot's force unit."""
        return u_scale(self.units or self.params)

    @property
    def dt(self) -> float:
        """The fast path's RK4 step for the robot: the paper's DEFAULT_DT in its time unit."""
        from workers.model.fast import DEFAULT_DT

        return robot_dt(self.units or self.params, DEFAULT_DT)

    @classmethod
    def for_robot(cls, robot, *, alpha: float | None = None, bounds: "Bounds | None" = None, **options) -> "OptimiseSettings":
        """The settings of `robot` (workers.model.robot.Robot): its model, ROA axes and actuator limits (or `bounds`)."""
        lyapunov = robot.lyapunov() if alpha is None else robot.lyapunov(alpha=alpha)
        return cls(lyapunov=lyapunov, bounds=bounds if bounds is not None else Bounds.for_robot(robot),
                   params=robot.params, **options)

    @classmethod
    def from_dict(cls, d: dict) -> "OptimiseSettings":
        b = d.get("bounds", {})
        return cls(
            lyapunov=OrbitalLyapunov(**d.get("lyapunov", {})),
            bounds=Bounds(**{k: tuple(v) for k, v in b.items()}),
            params=HopperParams(**d.get("params", {})),
            units=HopperParams(**d["units"]) if d.get("units") else None,
            **{k: d[k] for k in ("gradients", "fd_step", "maxiter", "ftol", "feasibility_tol", "solver") if k in d},
        )
