"""A robot as data: the hopper's physics, its actuator limits, its assumed regions of attraction and its
planning box. Every number the project computes is for one robot; the paper's hopper is `PAPER`.

Dynamic similarity. Two robots related by a change of units are the same hopper: with the leg length
scaled by lam, the mass by mu and gravity kept, the stiffness scales by mu / lam (k l0 / (m g) is kept),
forces by mu, speeds by sqrt(lam), heights by lam, times by sqrt(lam), the energy integrand's smoothing (a
power) by mu sqrt(lam) and the ROA axes by sqrt(lam) (speed) and lam (height). `Robot.scaled` builds the
image; `Units` converts states and controls between the two, so a test can ask every dimensionless
figure of both to agree. The solver's variable scaling (`force_unit`) and the fast path's step size
(`dt`) follow the robot's own units, so the image's computation is the original's, digit for digit up
to rounding.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field

from workers.model.params import DEFAULT_PARAMS, HopperParams

#: The paper's characteristic time sqrt(l0 / g) (s): the fast path's step DEFAULT_DT is the paper's, and
#: a robot's step is DEFAULT_DT scaled by its own time unit over this one (1.0 exactly for the paper).
PAPER_TIME_UNIT_SQ = DEFAULT_PARAMS.l0 / DEFAULT_PARAMS.g
#: The solver's force unit in body weights: the paper's 1 kN is 1.25 m g (80 kg x 10 m/s^2 x 1.25).
FORCE_UNIT_WEIGHTS = 1.25
NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_-]{0,39}$")
#: A foot angle bound must lie strictly inside (-pi/2, pi/2): a leg above the horizontal cannot touch down.
THETA_LIMIT = 1.57


class RobotError(ValueError):
    """A robot that is not physical or not consistent; `field` names the offending value."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"{field_name}: {message}")
        self.field = field_name
        self.message = message


def _positive_finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise RobotError(name, f"must be a number, got {value!r}") from None
    if isinstance(value, bool) or not (math.isfinite(v) and v > 0.0):
        raise RobotError(name, f"must be a positive finite number, got {value!r}")
    return v


def _range(name: str, value, *, lo_min: float | None = None) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise RobotError(name, f"must be a pair [low, high] of numbers, got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise RobotError(name, f"must be finite, got [{lo}, {hi}]")
    if not lo < hi:
        raise RobotError(name, f"is empty or reversed: [{lo:g}, {hi:g}] (low must be below high)")
    return (lo, hi)


@dataclass(frozen=True)
class Robot:
    """One hopper. `params` is the model (mass, gravity, leg, spring, smoothing, stance limit); `theta` the
    foot-angle bounds (rad); `p_c_max`, `p_r_max` the largest compression and restitution forces (N); `s1`
    (m/s) and `s2` (m) the assumed region of attraction's semi-axes; `xdot_range` (m/s) and `y_range` (m) the
    planning box, whose lowest apex height is at least the leg length."""

    name: str = "paper"
    params: HopperParams = DEFAULT_PARAMS
    theta: tuple[float, float] = (-0.5, 1.0)
    p_c_max: float = 10000.0
    p_r_max: float = 10000.0
    s1: float = 1.0
    s2: float = 0.3
    xdot_range: tuple[float, float] = (0.0, 7.0)
    y_range: tuple[float, float] = (1.0, 2.0)
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.match(self.name):
            raise RobotError("name", f"must be 1-40 lower-case letters, digits, '-' or '_', starting with a "
                                     f"letter, got {self.name!r}")
        for name in ("m", "g", "l0", "k"):
            _positive_finite(f"params.{name}", getattr(self.params, name))
        theta = _range("theta", self.theta)
        if not (-THETA_LIMIT < theta[0] and theta[1] < THETA_LIMIT):
            raise RobotError("theta", f"must lie inside (-{THETA_LIMIT}, {THETA_LIMIT}) rad, got [{theta[0]:g}, "
                                      f"{theta[1]:g}]")
        for name in ("p_c_max", "p_r_max", "s1", "s2"):
            object.__setattr__(self, name, _positive_finite(name, getattr(self, name)))
        xdot_range = _range("xdot_range", self.xdot_range)
        y_range = _range("y_range", self.y_range)
        if y_range[0] < self.params.l0:
            raise RobotError("y_range", f"its lowest apex height {y_range[0]:g} m is below the leg length "
                                        f"l0 = {self.params.l0:g} m (the leg could not touch down from there)")
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "xdot_range", xdot_range)
        object.__setattr__(self, "y_range", y_range)

    # --- units -----------------------------------------------------------------------------------------
    @property
    def time_unit(self) -> float:
        """sqrt(l0 / g), s."""
        return math.sqrt(self.params.l0 / self.params.g)

    @property
    def force_unit(self) -> float:
        """The solver's scale of P_c and P_r (N): z = u / (1 rad, force_unit, force_unit). 1000 N for the paper."""
        return force_unit(self.params)

    @property
    def dt(self) -> float:
        """The fast path's RK4 step for this robot (s): the paper's 1.25 ms in the robot's own time unit."""
        from workers.model.fast import DEFAULT_DT

        return robot_dt(self.params, DEFAULT_DT)

    # --- what the rest of the code takes ----------------------------------------------------------------
    def lyapunov(self, *, c: float = 1.0, alpha: float = 0.9):
        from workers.model.lyapunov import OrbitalLyapunov

        return OrbitalLyapunov(s1=self.s1, s2=self.s2, c=c, alpha=alpha)

    @property
    def box_center(self) -> tuple[float, float]:
        return (0.5 * sum(self.xdot_range), 0.5 * sum(self.y_range))

    def as_dict(self) -> dict:
        d = asdict(self)
        d["theta"], d["xdot_range"], d["y_range"] = list(self.theta), list(self.xdot_range), list(self.y_range)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Robot":
        """A robot from its stored or requested form; RobotError (naming the field) when it is not one."""
        d = dict(d)
        raw = d.pop("params", None) or {}
        if not isinstance(raw, dict):
            raise RobotError("params", f"must be an object, got {raw!r}")
        unknown = set(raw) - set(HopperParams.__dataclass_fields__)
        if unknown:
            raise RobotError("params", f"unknown field(s) {sorted(unknown)}")
        values = {}
        for name in ("m", "g", "l0", "k"):
            if name in raw:
                values[name] = _positive_finite(f"params.{name}", raw[name])
        for name in ("eps", "t_max"):
            if name in raw:
                v = raw[name]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 or (
                        name == "t_max" and v == 0):
                    raise RobotError(f"params.{name}", f"must be a {'positive' if name == 't_max' else 'non-negative'}"
                                                       f" finite number, got {v!r}")
                values[name] = float(v)
        unknown = set(d) - set(cls.__dataclass_fields__)
        if unknown:
            raise RobotError(sorted(unknown)[0], "is not a field of a robot")
        return cls(params=HopperParams(**values), **d)

    def scaled(self, lam: float, mu: float, name: str, description: str = "") -> "Robot":
        """The dynamically similar robot with its leg lam times and its mass mu times this one's (gravity kept)."""
        lam, mu = _positive_finite("lam", lam), _positive_finite("mu", mu)
        u = Units(lam, mu)
        p = self.params
        params = HopperParams(m=p.m * mu, g=p.g, l0=p.l0 * lam, k=p.k * mu / lam, eps=p.eps * u.power,
                              t_max=p.t_max * u.time)
        return Robot(name=name, params=params, theta=self.theta, p_c_max=self.p_c_max * u.force,
                     p_r_max=self.p_r_max * u.force, s1=self.s1 * u.speed, s2=self.s2 * u.length,
                     xdot_range=(self.xdot_range[0] * u.speed, self.xdot_range[1] * u.speed),
                     y_range=(self.y_range[0] * u.length, self.y_range[1] * u.length), description=description)


def force_unit(params: HopperParams) -> float:
    """FORCE_UNIT_WEIGHTS body weights (N): exactly 1000.0 for the paper's 80 kg at g = 10."""
    return FORCE_UNIT_WEIGHTS * params.m * params.g


def robot_dt(params: HopperParams, base_dt: float) -> float:
    """base_dt (a step size for the paper's hopper) in the time unit of `params`: exactly base_dt for the paper."""
    ratio = (params.l0 / params.g) / PAPER_TIME_UNIT_SQ
    return base_dt if ratio == 1.0 else base_dt * math.sqrt(ratio)


@dataclass(frozen=True)
class Units:
    """The change of units from a robot to its image under (lam, mu): multiply a quantity of the first by
    the factor of its kind to get the corresponding quantity of the second."""

    lam: float
    mu: float

    @property
    def length(self) -> float:
        return self.lam

    @property
    def speed(self) -> float:
        return math.sqrt(self.lam)

    @property
    def time(self) -> float:
        return math.sqrt(self.lam)

    @property
    def force(self) -> float:
        return self.mu

    @property
    def energy(self) -> float:
        return self.mu * self.lam

    @property
    def power(self) -> float:
        return self.mu * math.sqrt(self.lam)

    def state(self, x):
        """An apex state (xdot, y) of the first robot in the second's units."""
        return (float(x[0]) * self.speed, float(x[1]) * self.length)

    def control(self, u):
        """A control (theta, P_c, P_r): the angle is kept, the forces scale."""
        return (float(u[0]), float(u[1]) * self.force, float(u[2]) * self.force)


PAPER = Robot(description="The paper's hopper: 80 kg, 1 m leg, 32 kN/m spring, g = 10 "
                          "(../shared/reference/README.md).")
#: The second preset: the paper's hopper scaled geometrically to half its leg (lam = 0.5, mu = lam^3: a 10 kg
#: hopper of the same build), so every dimensionless figure of it must equal the paper's.
SMALL = PAPER.scaled(0.5, 0.125, "small", "The paper's hopper scaled to a 0.5 m leg and 10 kg (lam = 0.5, mu = "
                                          "lam^3): dynamically similar, k = 8 kN/m, forces up to 1.25 kN.")
PRESETS: dict[str, Robot] = {r.name: r for r in (PAPER, SMALL)}
DEFAULT_ROBOT = PAPER.name


def map_state(x, source: Robot, target: Robot) -> tuple[float, float]:
    """An apex state of `source` at the same Froude number and relative height on `target`: xdot scaled by
    sqrt(g' l0' / (g l0)), y by l0' / l0 (for a dynamically similar pair, exactly `Units.state`). How the
    paper's scenarios are placed on another robot."""
    ps, pt = source.params, target.params
    return (float(x[0]) * math.sqrt((pt.g * pt.l0) / (ps.g * ps.l0)), float(x[1]) * (pt.l0 / ps.l0))


def similarity(source: Robot, target: Robot) -> Units:
    """The change of units from `source` to `target` when they are dynamically similar (same gravity); ValueError
    naming the first quantity that breaks the similarity otherwise."""
    ps, pt = source.params, target.params
    if ps.g != pt.g:
        raise ValueError(f"gravity differs ({ps.g:g} vs {pt.g:g}): the scaling rule keeps it")
    u = Units(pt.l0 / ps.l0, pt.m / ps.m)
    expected = source.scaled(u.lam, u.mu, target.name)
    for name in ("k", "eps", "t_max"):
        a, b = getattr(expected.params, name), getattr(pt, name)
        if not math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-300):
            raise ValueError(f"params.{name} is {b:g}, the similar robot's would be {a:g}")
    for name in ("p_c_max", "p_r_max", "s1", "s2"):
        a, b = getattr(expected, name), getattr(target, name)
        if not math.isclose(a, b, rel_tol=1e-12):
            raise ValueError(f"{name} is {b:g}, the similar robot's would be {a:g}")
    return u


def paper_point_on(x, robot: Robot) -> tuple[float, float]:
    """A point of the paper's (a default fixed point, a validation point, a scenario's state) placed on `robot`:
    map_state, then kept inside the robot's box (its speeds within the box, its height above the leg and at most
    the box's top). A similar robot's mapped points lie inside already and are not moved; another robot's box may
    be narrower than the map (issue 31's trial: the paper's (7, 1.3) mapped onto a 5 m/s box at 6.26 m/s)."""
    if robot == PAPER:
        return (float(x[0]), float(x[1]))
    a, b = map_state(x, PAPER, robot)
    (x0, x1), (y0, y1) = robot.xdot_range, robot.y_range
    inside_y = y0 + 1e-3 * (y1 - y0)  # the box's bottom is the ground limit (not valid itself)
    return (min(max(a, x0), x1), min(max(b, inside_y), y1))
