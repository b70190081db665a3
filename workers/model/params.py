"""Physical parameters of the spring-mass hopper (values from the paper authors' data files)."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True, slots=True)
class HopperParams:
    """Point-mass hopper on a massless spring leg.

    Defaults are the model of ../shared/reference/README.md: note g = 10, not 9.81.
    ``t_max`` bounds the stance: mid-stance and take-off must both come within
    ``t_max`` seconds of touchdown, or the step is reported as failed.
    """

    m: float = 80.0  # kg
    g: float = 10.0  # m/s^2
    l0: float = 1.0  # m, leg length at touchdown and take-off
    k: float = 32000.0  # N/m, leg spring
    eps: float = 0.01  # smoothing of |x| in the energy integrand: sqrt(x^2 + eps^2)
    t_max: float = 2.0  # s

    def __post_init__(self) -> None:
        for name in ("m", "g", "l0", "t_max"):
            value = getattr(self, name)
            if not (value > 0.0) or value != value or value == float("inf"):
                raise ValueError(f"HopperParams.{name} must be a positive finite number, got {value!r}")
        if not (self.k >= 0.0 and self.eps >= 0.0):
            raise ValueError("HopperParams.k and HopperParams.eps must be non-negative")

    def as_dict(self) -> dict[str, float]:
        return asdict(self)

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        """The order the compiled kernels take: (m, g, l0, k, eps, t_max)."""
        return (self.m, self.g, self.l0, self.k, self.eps, self.t_max)


DEFAULT_PARAMS = HopperParams()
