"""A plan drawn like the paper's Fig. 6/7: the tree, the ROA ellipses of the path's fixed points,
the path, and the controls of every step."""

from __future__ import annotations

import io

import numpy as np


def plan_figure_png(request: dict, result: dict, s=(1.0, 0.3), c: float = 1.0) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    fig, (ax, axu) = plt.subplots(1, 2, figsize=(11, 4.4), gridspec_kw={"width_ratios": [1.6, 1]})
    start, goal = request["start"], request["goal"]
    for node in result.get("tree") or []:
        if node["parent"] >= 0:
            p = result["tree"][node["parent"]]["state"]
            ax.plot([p[0], node["state"][0]], [p[1], node["state"][1]], color="0.8", lw=0.7, zorder=1)
    w, h = 2 * s[0] * np.sqrt(c), 2 * s[1] * np.sqrt(c)
    for st in result["steps"]:
        fp = st["fixed_point"]
        ax.add_patch(Ellipse(fp, w, h, fill=False, color="#3b6ea8", lw=0.9, alpha=0.7, zorder=2))
        ax.plot(*fp, "+", color="#3b6ea8", zorder=3)
    ax.add_patch(Ellipse(goal, w * np.sqrt(0.1), h * np.sqrt(0.1), fill=False, color="#b03030", ls="--", zorder=2))
    path = [start] + [st["next_state"] for st in result["steps"]]
    ax.plot([p[0] for p in path], [p[1] for p in path], "o-", color="k", ms=3.5, lw=1.4, zorder=4, label="apex states")
    ax.plot(*start, "s", color="#2a8a2a", ms=8, zorder=5, label="start")
    ax.plot(*goal, "*", color="#b03030", ms=12, zorder=5, label="goal")
    ax.set_xlabel("apex velocity xdot (m/s)")
    ax.set_ylabel("apex height y (m)")
    ax.set_xlim(0, 7)
    ax.set_ylim(1.0, 2.0)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"{result['status']}: {result['n_steps']} steps, tree {result['tree_size']} nodes "
                 f"({result.get('planner', '')}, policy {result.get('policy_id')})", fontsize=9)
    k = np.arange(1, len(result["steps"]) + 1)
    if len(k):
        u = np.array([st["control"] for st in result["steps"]])
        axu.plot(k, u[:, 0], "o-", color="k", label="θ (rad)")
        axu.set_ylabel("θ (rad)")
        ax2 = axu.twinx()
        ax2.bar(k - 0.15, u[:, 1] / 1000, width=0.3, color="#3b6ea8", alpha=0.7, label="P_c (kN)")
        ax2.bar(k + 0.15, u[:, 2] / 1000, width=0.3, color="#d08a2a", alpha=0.7, label="P_r (kN)")
        ax2.set_ylabel("force (kN)")
        ax2.legend(loc="upper right", fontsize=8)
        axu.legend(loc="upper left", fontsize=8)
    axu.set_xticks(k)
    axu.set_xlabel("step")
    axu.set_title("controls per step", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()
