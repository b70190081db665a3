"""The paper's trajectory optimisation (Eqs. 5-7) for one initial condition.

    minimise    MCOT(x_k, u)                                    (Eq. 5, 8)
    subject to  x_{k+1} = P(x_k, u)                             (Eq. 6: the apex-to-apex map)
                V(x_{k+1}; x_i) <= (1 - alpha) V(x_k; x_i)      (Eq. 7: the decay of the orbital Lyapunov function)
                u_lo <= u <= u_hi

The decision variable is scaled, z = u / (1 rad, 1 kN, 1 kN), so that all three are O(1).
One call of the fast model evaluates a point and its three finite-difference neighbours.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov, apex_map

#: u = z * U_SCALE
U_SCALE = np.array([1.0, 1000.0, 1000.0])
#: objective and constraint assigned where the step fails or does not move forward
PENALTY = 10.0


def is_penalty(f: float) -> bool:
    """True when an objective value is the failed-step penalty, not a cost of transport (MCOTs
    here are O(1); anything above half the penalty can only come from it)."""
    return f >= 0.5 * PENALTY


@dataclass(frozen=True)
class Bounds:
    theta: tuple[float, float] = (0.0, 1.0)  # rad
    p_c: tuple[float, float] = (0.0, 10000.0)  # N
    p_r: tuple[float, float] = (0.0, 10000.0)  # N

    def scaled(self) -> list[tuple[float, float]]:
        return [(lo / s, hi / s) for (lo, hi), s in zip((self.theta, self.p_c, self.p_r), U_SCALE)]

    def clip(self, u: np.ndarray) -> np.ndarray:
        lo = np.array([self.theta[0], self.p_c[0], self.p_r[0]])
        hi = np.array([self.theta[1], self.p_c[1], self.p_r[1]])
        return np.clip(u, lo, hi)


@dataclass(frozen=True)
class OptimiseSettings:
    """Everything a job's solves depend on; stored with the job."""

    lyapunov: OrbitalLyapunov = field(default_factory=OrbitalLyapunov)
    bounds: Bounds = field(default_factory=Bounds)
    params: HopperParams = DEFAULT_PARAMS
    fd_step: float = 1e-6  # forward-difference step in scaled units
    maxiter: int = 200
    ftol: float = 1e-10
    feasibility_tol: float = 1e-9  # slack allowed on the scaled decay constraint

    def as_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "OptimiseSettings":
        b = d.get("bounds", {})
        return cls(
            lyapunov=OrbitalLyapunov(**d.get("lyapunov", {})),
            bounds=Bounds(**{k: tuple(v) for k, v in b.items()}),
            params=HopperParams(**d.get("params", {})),
            **{k: d[k] for k in ("fd_step", "maxiter", "ftol", "feasibility_tol") if k in d},
        )


def mcot_objective(mcot: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Eq. 5: the mechanical cost of transport of the step (PENALTY where it fails)."""
    return np.where(ok, mcot, PENALTY)


def decay_constraint(v_next: np.ndarray, v_k: float, alpha: float, ok: np.ndarray) -> np.ndarray:
    """Eq. 7 scaled by V_k: (1 - alpha) - V(x_{k+1}) / V(x_k) >= 0 (-PENALTY where the step fails)."""
    return np.where(ok, (1.0 - alpha) - v_next / v_k, -PENALTY)


class DecayProblem:
    """One initial condition x_k of the fixed point x_i. ``evaluate(z)`` returns
    (objective, its gradient, constraint, its gradient) from a single batched model call,
    and remembers the last point so that SLSQP's separate calls for f, f', c, c' cost one."""

    def __init__(self, x_i, x_k, settings: OptimiseSettings):
        self.x_i = np.asarray(x_i, dtype=float)
        self.x_k = np.asarray(x_k, dtype=float)
        self.settings = settings
        self.v_k = float(settings.lyapunov.value(self.x_k, self.x_i))
        self._states = np.tile(self.x_k, (4, 1))
        self._offsets = np.vstack([np.zeros(3), np.eye(3) * settings.fd_step])
        self._key: bytes | None = None
        self._value = None
        self.nfev = 0  # trajectories simulated

    def simulate(self, u: np.ndarray):
        """(ok, mcot, next states, V_next) for the controls u (rows)."""
        s = self.settings
        u = np.atleast_2d(u)
        b = apex_map(np.tile(self.x_k, (len(u), 1)), u, s.params, parallel=False)
        # A step that ends behind its start has no meaningful cost of transport (MCOT < 0).
        ok = b.ok & (b.distance > 0.0)
        v_next = s.lyapunov.value(b.next_states, self.x_i)
        self.nfev += len(u)
        return ok, b.mcot, b.next_states, v_next

    def evaluate(self, z: np.ndarray):
        key = z.tobytes()
        if key != self._key:
            zz = z + self._offsets
            ok, mcot, _, v_next = self.simulate(zz * U_SCALE)
            f = mcot_objective(mcot, ok)
            c = decay_constraint(v_next, self.v_k, self.settings.lyapunov.alpha, ok)
            h = self.settings.fd_step
            self._key, self._value = key, (f[0], (f[1:] - f[0]) / h, c[0], (c[1:] - c[0]) / h)
        return self._value
