"""The orbital Lyapunov function V(x; x_i) = (x - x_i)^T S (x - x_i) and samplers of its region of attraction."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

#: Absolute slack on the decay condition: V_k+1 this far above the bound still meets it (round-off).
DECAY_ATOL = 1e-15


@dataclass(frozen=True, slots=True)
class OrbitalLyapunov:
    """S = diag(1/s1^2, 1/s2^2); region of attraction {V <= c}; required decay V_{k+1} <= (1 - alpha) V_k."""

    s1: float = 1.0
    s2: float = 0.3
    c: float = 1.0
    alpha: float = 0.9

    def __post_init__(self) -> None:
        if not (self.s1 > 0 and self.s2 > 0 and self.c > 0):
            raise ValueError("s1, s2 and c must be positive")
        if not (0.0 <= self.alpha <= 1.0):
            raise ValueError(f"alpha must lie in [0, 1], got {self.alpha}")

    @property
    def S(self) -> np.ndarray:
        return np.diag([1.0 / self.s1**2, 1.0 / self.s2**2])

    @property
    def deltas(self) -> tuple[float, float]:
        """(delta_xdot, delta_y) = (s1 sqrt(c), s2 sqrt(c)): the semi-axes of the ROA ellipse."""
        return (self.s1 * np.sqrt(self.c), self.s2 * np.sqrt(self.c))

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def value(self, x, x_i) -> np.ndarray:
        """V(x; x_i), batched over rows of x (and of x_i)."""
        return orbital_lyapunov(x, x_i, self.s1, self.s2)

    def at(self, x, x_i) -> float:
        """V(x; x_i) of one state, in plain floats (the planner's inner loop calls it per node)."""
        a = (x[0] - x_i[0]) / self.s1
        b = (x[1] - x_i[1]) / self.s2
        return float(a * a + b * b)

    def decay_bound(self, v_k) -> np.ndarray:
        """(1 - alpha) V_k: the largest V_{k+1} the decay condition (paper Eq. 7) allows."""
        return (1.0 - self.alpha) * np.asarray(v_k, dtype=float)

    def tightened(self, share: float) -> "OrbitalLyapunov":
        """The same function with its decay bound (1 - alpha) moved `share` of itself inside."""
        return replace(self, alpha=1.0 - (1.0 - share) * (1.0 - self.alpha))

    def decay_holds(self, v_next, v_k, *, rtol: float = 0.0, atol: float = DECAY_ATOL):
        """Eq. 7 holds: V_{k+1} <= (1 - alpha) V_k, with a relative slack rtol on the bound (the
        caller's tolerance: the solver's feasibility_tol, the store check's re-simulation error).
        Batched like decay_bound; NaN (a failed step) never holds."""
        return np.asarray(v_next, dtype=float) <= self.decay_bound(v_k) * (1.0 + rtol) + atol

    def grid(self, fixed_point, level_values, angles: int = 21) -> "InitialConditions":
        """The grid of these level values (V on the ellipse, in [0, c]) x angles."""
        return grid_initial_conditions(fixed_point, level_values, angles, self.s1, self.s2)

    def evenly_spaced_grid(self, fixed_point, n_levels: int = 5, angles: int = 21) -> "InitialConditions":
        """The paper's grid: n_levels level values linspace(0, c, n_levels) x angles."""
        return self.grid(fixed_point, evenly_spaced_levels(n_levels, self.c), angles)

    def random(self, fixed_point, n: int, seed: int | list[int]) -> "InitialConditions":
        return random_initial_conditions(fixed_point, n, seed, self.s1, self.s2, self.c)


def orbital_lyapunov(x, x_i, s1: float = 1.0, s2: float = 0.3) -> np.ndarray:
    """V(x; x_i) = (x - x_i)^T diag(1/s1^2, 1/s2^2) (x - x_i)."""
    d = np.asarray(x, dtype=float) - np.asarray(x_i, dtype=float)
    return (d[..., 0] / s1) ** 2 + (d[..., 1] / s2) ** 2


@dataclass(frozen=True)
class InitialConditions:
    states: np.ndarray  # (N, 2)
    ic_level: np.ndarray  # (N,) the level value V of each initial condition's ellipse on the grid, NaN for random ones
    angle_index: np.ndarray  # (N,) int, -1 for random samples

    def __len__(self) -> int:
        return len(self.states)


def evenly_spaced_levels(n: int, c: float) -> tuple[float, ...]:
    """n level values linspace(0, c, n), endpoints included: the paper's grid's (5 on c = 1)."""
    if int(n) < 1:
        raise ValueError("a grid needs levels >= 1 and angles >= 1")
    return tuple(np.linspace(0.0, c, int(n)).tolist())


def grid_initial_conditions(fixed_point, level_values, angles: int = 21, s1: float = 1.0,
                            s2: float = 0.3) -> InitialConditions:
    """The grid: level values (the paper's: linspace(0, 1, 5)) x angles linspace(0, 2 pi, A), endpoint
    included, x = x_i + (s1 sqrt(level) cos(phi), s2 sqrt(level) sin(phi)); level-major order as in the table."""
    level_values = np.asarray(level_values, dtype=float)
    if len(level_values) < 1 or angles < 1:
        raise ValueError("the grid needs at least one level and one angle")
    lv = np.repeat(level_values, angles)
    ai = np.tile(np.arange(angles), len(level_values))
    phi = np.linspace(0.0, 2.0 * np.pi, angles)[ai]
    r = np.sqrt(lv)
    xi = np.asarray(fixed_point, dtype=float)
    states = np.c_[xi[0] + s1 * r * np.cos(phi), xi[1] + s2 * r * np.sin(phi)]
    return InitialConditions(states, ic_level=lv, angle_index=ai)


def random_initial_conditions(fixed_point, n: int, seed: int | list[int], s1: float = 1.0, s2: float = 0.3,
                              c: float = 1.0) -> InitialConditions:
    """n states uniform (by area) inside the ellipse V <= c, reproducible from the seed."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(c * rng.uniform(0.0, 1.0, n))
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    xi = np.asarray(fixed_point, dtype=float)
    states = np.c_[xi[0] + s1 * r * np.cos(phi), xi[1] + s2 * r * np.sin(phi)]
    return InitialConditions(states, np.full(n, np.nan), np.full(n, -1))
