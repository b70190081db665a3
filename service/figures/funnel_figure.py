"""A policy's verified funnels: each fixed point's assumed region V <= c (outline), its verified
level V <= c* filled inside it, and the sampled states that failed the condition (x)."""

from __future__ import annotations

import io

import numpy as np

from db.records import FunnelRecord
from service.planning.space import PlanningBox
from workers.model import OrbitalLyapunov
from workers.model.robot import PAPER, Robot

ASSUMED, VERIFIED, FAILED, CENTRE = "0.45", "#3b6ea8", "#b03030", "black"


def funnel_figure_png(funnels: list[FunnelRecord], *, title: str, lyapunov: OrbitalLyapunov | None = None,
                      box: PlanningBox | None = None, robot: Robot = PAPER) -> bytes:
    """The robot's ellipses (lyapunov), box and leg length (the line below which no apex is valid) unless given."""
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    box = PlanningBox.for_robot(robot) if box is None else box
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Ellipse

    fig, ax = plt.subplots(figsize=(9.0, 5.4))
    s1, s2 = lyapunov.s1, lyapunov.s2
    for f in funnels:
        centre = (f.fixed_xdot, f.fixed_y)
        ax.add_patch(Ellipse(centre, 2 * s1 * np.sqrt(f.c), 2 * s2 * np.sqrt(f.c), fill=False, ec=ASSUMED, lw=0.8,
                             ls="--", zorder=2))
        if f.c_star > 0:
            ax.add_patch(Ellipse(centre, 2 * s1 * np.sqrt(f.c_star), 2 * s2 * np.sqrt(f.c_star), fc=VERIFIED,
                                 alpha=0.18, ec=VERIFIED, lw=1.0, zorder=1))
        ax.plot(*centre, "+", color=CENTRE, ms=5, zorder=4)
        ax.annotate(f"{f.c_star:.2f}", centre, textcoords="offset points", xytext=(3, 3), fontsize=6.5, zorder=5)
        if f.failures:
            bad = np.array([(r[0], r[1]) for r in f.failures])
            ax.plot(bad[:, 0], bad[:, 1], "x", color=FAILED, ms=2.5, mew=0.6, zorder=3)
    ax.axhline(robot.params.l0, color="0.8", lw=0.6)
    ax.set_xlim(box.xdot[0] - 1.2 * s1, box.xdot[1] + 1.2 * s1)
    ax.set_ylim(box.y[0] - 1.2 * s2, box.y[1] + 1.2 * s2)
    ax.set_xlabel("apex velocity xdot (m/s)")
    ax.set_ylabel("apex height y (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(handles=[Line2D([], [], color=ASSUMED, ls="--", label="assumed V <= c"),
                       Line2D([], [], color=VERIFIED, lw=6, alpha=0.3, label="verified V <= c* (c* printed)"),
                       Line2D([], [], color=FAILED, marker="x", ls="", label="sampled state failing the condition")],
              fontsize=7, loc="upper right")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()
