"""NEW_FIXED_POINT of Algorithm 1: where the limit cycle a step aims at is placed, so that the node it
starts from lies at a given level of that cycle's funnel (the paper: on its boundary)."""

from __future__ import annotations

import math

import numpy as np

from service.planning.sampling import UniformSampler
from service.planning.space import AssumedFunnels, SpaceInformation

#: A new sample is drawn when the fixed point falls outside the valid states, at most this many times per
#: iteration (near the box's edge all of them can: then the iteration is rejected).
MAX_RESAMPLES = 32


def new_fixed_point(x_near, x_rand, deltas: tuple[float, float], to_paper: tuple[float, float] = (1.0, 1.0)
                    ) -> tuple[float, float]:
    """x_near + (d_xdot cos phi, d_y sin phi), phi = atan2(y_rand - y_near, xdot_rand - xdot_near) (the paper's; for
    another robot the differences mapped onto the paper's hopper by `to_paper`: SpaceInformation.to_paper)."""
    phi = math.atan2((x_rand[1] - x_near[1]) * to_paper[1], (x_rand[0] - x_near[0]) * to_paper[0])
    return (x_near[0] + deltas[0] * math.cos(phi), x_near[1] + deltas[1] * math.sin(phi))


class FunnelPlacement:
    """NEW_FIXED_POINT over a space's funnels: x_near at V = funnel_scale of the new fixed point's funnel
    (assumed: the region of attraction; verified: funnel_scale x c* there)."""

    def __init__(self, si: SpaceInformation, funnel_scale: float = 1.0):
        self.si = si
        self.funnel_scale = float(funnel_scale)
        scale = math.sqrt(funnel_scale)
        self.deltas = (si.lyapunov.deltas[0] * scale, si.lyapunov.deltas[1] * scale)
        # (s1, s2): one ellipse unit; verified funnels scale it by sqrt(funnel_scale c*) per fixed point
        self.base_deltas = (si.lyapunov.s1, si.lyapunov.s2)
        self.verified = not isinstance(si.funnels, AssumedFunnels)
        self.uniform = UniformSampler(si.box)

    def choose(self, x_near, x_rand, rng: np.random.Generator, fraction: float | None = None
               ) -> tuple[float, float] | None:
        """The fixed point towards x_rand; resampled (a bounded number of times) while it is not valid.
        fraction: x_near at that fraction of funnel_scale (SST draws one per step); None: at funnel_scale."""
        valid = self.si.validity
        if self.verified:
            place = lambda x, towards: self.on_verified(x, towards, fraction)  # noqa: E731
        else:
            root = 1.0 if fraction is None else math.sqrt(fraction)
            deltas = self.deltas if fraction is None else (self.deltas[0] * root, self.deltas[1] * root)
            place = lambda x, towards: new_fixed_point(x, towards, deltas, self.si.to_paper)  # noqa: E731
        x_fixed = place(x_near, x_rand)
        for _ in range(MAX_RESAMPLES):
            if x_fixed is not None and valid(x_fixed):
                return x_fixed
            x_fixed = place(x_near, self.uniform.sample(rng))
        return x_fixed if x_fixed is not None and valid(x_fixed) else None

    def on_verified(self, x_near, towards, fraction: float | None = None) -> tuple[float, float] | None:
        """On verified funnels: x_near on the boundary of funnel_scale x c* of the new fixed point. c* is looked
        up where x_near is, then where the point lands, shrinking until the level at the landing point covers
        x_near; None where no verified funnel is near."""
        funnels, level = self.si.funnels, self.si.funnels.level(x_near)
        funnel_scale = self.funnel_scale if fraction is None else self.funnel_scale * fraction
        for _ in range(4):
            if level <= 0.0:
                return None
            scale = math.sqrt(funnel_scale * level)
            x_fixed = new_fixed_point(x_near, towards, (self.base_deltas[0] * scale, self.base_deltas[1] * scale),
                                      self.si.to_paper)
            there = funnels.level(x_fixed)
            if there >= level * (1.0 - 1e-12):
                return x_fixed
            level = there
        return None
