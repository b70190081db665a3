"""Validation of a controller as in the paper's Sec. VI-C and Fig. 5.

For a fixed point x_i: the 11 x 41 grid of initial conditions (those with apex height
<= l0 left out), one step with the controller's u, the share of V(x_{k+1}) in the bins of
Fig. 5, the share with V_{k+1} < V_k; then further steps on the same fixed point, counting
initial conditions whose V ever increases. V always comes from the simulated step, never
from the controller.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np

from workers.jobspec import DEFAULT_VALIDATION_POINTS  # noqa: F401 (named here before jobspec held it)
from workers.model import HopperParams, OrbitalLyapunov, apex_map
from workers.model.robot import PAPER, Robot

BIN_EDGES = (0.0, 0.1, 0.2, 0.3, 0.5, 1.0, np.inf)
BIN_LABELS = ("[0, 0.1)", "[0.1, 0.2)", "[0.2, 0.3)", "[0.3, 0.5)", "[0.5, 1)", ">= 1")
#: A rise of V smaller than this is not counted as an increase: 1 % of the first level of the
#: 11 x 41 grid (0.1). Below it V sits at the policy's own accuracy floor: the closed loop settles
#: a little off x_i (measured V ~ 4e-4 for the dense policy) and drifts there by ~1e-5.
INCREASE_TOL = 1e-3

Controller = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (x_i (N,2), x_k (N,2)) -> u (N,3)


@dataclass
class ValidationResult:
    fixed_point: tuple[float, float]
    n: int
    bins: list[float]  # share of V(x_k+1) per BIN_LABELS
    below_0_1: float
    below_0_3: float
    decreased: float  # share with V_k+1 < V_k, over the initial conditions off the fixed point
    max_v_next: float
    failed_steps: int  # first steps that failed physically (counted in ">= 1")
    further_steps: int
    n_increasing: int  # initial conditions whose V rose during the further steps (or whose step failed)
    v_final_median: float  # median V after the further steps: the closed loop's accuracy floor

    def as_dict(self) -> dict:
        return asdict(self)


def validation_states(fixed_point, grid=(11, 41), lyapunov: OrbitalLyapunov | None = None,
                      params: HopperParams | None = None, *, robot: Robot = PAPER) -> np.ndarray:
    """The Fig. 5 grid around fixed_point in the robot's ellipse, above its leg length."""
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    params = robot.params if params is None else params
    ic = lyapunov.evenly_spaced_grid(fixed_point, *grid)
    return ic.states[ic.states[:, 1] > params.l0 * (1.0 + 1e-9)]  # relative: any leg


def fig5_bins(v_next: np.ndarray) -> list[float]:
    counts, _ = np.histogram(np.where(np.isfinite(v_next), v_next, np.inf), bins=np.array(BIN_EDGES))
    return (counts / max(len(v_next), 1)).tolist()


def validate_controller(controller: Controller, fixed_point, *, grid=(11, 41), steps: int = 10,
                        lyapunov: OrbitalLyapunov | None = None, params: HopperParams | None = None,
                        states: np.ndarray | None = None, robot: Robot = PAPER) -> ValidationResult:
    """lyapunov and params: default the robot's (the paper's hopper)."""
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    params = robot.params if params is None else params
    x_i = np.asarray(fixed_point, dtype=float)
    x0 = validation_states(fixed_point, grid, lyapunov, params) if states is None else np.asarray(states, float)
    xi = np.tile(x_i, (len(x0), 1))
    v0 = lyapunov.value(x0, x_i)
    b = apex_map(x0, controller(xi, x0), params)
    v1 = np.where(b.ok, lyapunov.value(b.next_states, x_i), np.inf)
    off = v0 > 0
    # further steps on the same fixed point, from the simulated states
    x, v, alive = b.next_states.copy(), v1.copy(), b.ok.copy()
    increased = ~b.ok
    for _ in range(steps):
        if not alive.any():
            break
        idx = np.where(alive)[0]
        bb = apex_map(x[idx], controller(xi[idx], x[idx]), params)
        vn = np.where(bb.ok, lyapunov.value(bb.next_states, x_i), np.inf)
        increased[idx] |= (vn > v[idx] + INCREASE_TOL) | ~bb.ok
        x[idx[bb.ok]] = bb.next_states[bb.ok]
        v[idx] = vn
        alive[idx[~bb.ok]] = False
    return ValidationResult(
        fixed_point=(float(x_i[0]), float(x_i[1])), n=len(x0), bins=fig5_bins(v1),
        below_0_1=float(np.mean(v1 < 0.1)), below_0_3=float(np.mean(v1 < 0.3)),
        decreased=float(np.mean(v1[off] < v0[off])) if off.any() else float("nan"),
        max_v_next=float(np.max(v1)), failed_steps=int((~b.ok).sum()), further_steps=steps,
        n_increasing=int(increased.sum()), v_final_median=float(np.median(v)),
    )


def policy_controller(policy) -> Controller:
    return lambda x_i, x_k: policy(x_i, x_k)


def plot_fig5(results: list[ValidationResult], path, title: str = "", grid=(11, 41),
              paper: dict[tuple[float, float], list[float]] | None = None) -> None:
    """Histogram of V(x_k+1) per validation fixed point, like the paper's Fig. 5; where `paper` has the
    paper's own policy for a fixed point, its bars stand beside ours."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paper = paper or {}
    fig, axes = plt.subplots(1, len(results), figsize=(4.6 * len(results), 4.0), squeeze=False)
    x = np.arange(len(BIN_LABELS))
    for ax, r in zip(axes[0], results):
        theirs = paper.get(tuple(r.fixed_point))
        width = 0.4 if theirs else 0.8
        ax.bar(x - (width / 2 if theirs else 0), [100 * b for b in r.bins], width=width, color="#3b6ea8", label="ours")
        if theirs:
            ax.bar(x + width / 2, [100 * b for b in theirs], width=width, color="#d08a2a", label="the paper's policy")
            ax.legend(fontsize=8)
        ax.set_xticks(x, BIN_LABELS, rotation=35, fontsize=8)
        ax.set_ylim(0, 105)
        ax.set_ylabel("% of initial conditions")
        ax.set_xlabel("V(x_k+1)")
        dropped = grid[0] * grid[1] - r.n
        note = (f"\nn = {r.n}: {dropped} grid point{'s' * (dropped != 1)} at apex height <= l0 dropped "
                "(no touchdown)") if dropped > 0 else ""
        ax.set_title(f"x_i = ({r.fixed_point[0]:g}, {r.fixed_point[1]:g}), n = {r.n}\n"
                     f"< 0.1: {100 * r.below_0_1:.1f} %, < 0.3: {100 * r.below_0_3:.1f} %{note}", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
