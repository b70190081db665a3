"""A plan drawn like the paper's Fig. 6/7: the tree, the region of attraction of every fixed
point on the path, the path with its apex states, the goal region, and the controls per step.
A plan that was not found is drawn with its tree and the node closest to the goal."""

from __future__ import annotations

import io

import numpy as np

from service.planning.goal import GOAL_V
from service.planning.result import PlanResult
from service.planning.space import PlanningBox
from workers.model import OrbitalLyapunov
from workers.model.robot import PAPER, Robot

TREE, ROA, PATH, START, GOAL = "0.72", "#3b6ea8", "black", "#2a8a2a", "#b03030"


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_plan(ax, plan: PlanResult, start, goal, lyapunov: OrbitalLyapunov | None = None,
              box: PlanningBox | None = None, *, robot: Robot = PAPER) -> None:
    """The plan in the (xdot, y) plane of apex states, on `ax`: the robot's ellipses (lyapunov) and box unless given."""
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
    box = PlanningBox.for_robot(robot) if box is None else box
    from matplotlib.lines import Line2D
    from matplotlib.patches import Ellipse

    tree = plan.tree or []
    segs = [(tree[n.parent].state, n.state) for n in tree if n.parent >= 0]
    if segs:
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(segs, colors=TREE, linewidths=0.6, zorder=1))
        pts = np.array([n.state for n in tree])
        ax.plot(pts[:, 0], pts[:, 1], ".", color=TREE, ms=2.5, zorder=1)
    d1, d2 = lyapunov.deltas
    fixed = [s.fixed_point for s in plan.steps]
    for fp in fixed:
        ax.add_patch(Ellipse(fp, 2 * d1, 2 * d2, fill=False, ec=ROA, lw=1.0, alpha=0.8, zorder=2))
    if fixed:
        f = np.array(fixed)
        ax.plot(f[:, 0], f[:, 1], "+", color=ROA, ms=7, mew=1.4, zorder=3)
    g = np.sqrt(GOAL_V)
    ax.add_patch(Ellipse(goal, 2 * d1 * g, 2 * d2 * g, fill=True, fc=GOAL, alpha=0.15, ec=GOAL, ls="--", zorder=2))
    path = [tuple(start)] + [s.next_state for s in plan.steps]
    if plan.closest is not None and tree and plan.closest.index is not None:
        idx, node = [], plan.closest.index
        while node != -1:
            idx.append(node)
            node = tree[node].parent
        path = [tree[i].state for i in reversed(idx)]
    p = np.array(path)
    ax.plot(p[:, 0], p[:, 1], "o-", color=PATH, ms=3.5, lw=1.5, zorder=4)
    for k, (a, b) in enumerate(p[1:], 1):
        ax.annotate(str(k), (a, b), textcoords="offset points", xytext=(4, 4), fontsize=7, zorder=6)
    ax.plot(*start, "s", color=START, ms=8, zorder=5)
    ax.plot(*goal, "*", color=GOAL, ms=13, zorder=5)
    if plan.closest is not None:
        ax.plot(*plan.closest.state, "X", color="#d08a2a", ms=9, zorder=5)
    # Limits that hold every ellipse whole (never clipped), at least the planning box.
    xs = [box.xdot[0], box.xdot[1]] + [fp[0] - d1 for fp in fixed] + [fp[0] + d1 for fp in fixed]
    ys = [box.y[0], box.y[1]] + [fp[1] - d2 for fp in fixed] + [fp[1] + d2 for fp in fixed]
    if tree:
        xs += [n.state[0] for n in tree]
        ys += [n.state[1] for n in tree]
    ax.set_xlim(min(xs) - 0.15, max(xs) + 0.15)
    ax.set_ylim(min(ys) - 0.05, max(ys) + 0.05)
    ax.axhline(robot.params.l0, color="0.5", lw=0.8, ls=":", zorder=0)
    ax.set_xlabel("apex velocity ẋ (m/s)")
    ax.set_ylabel("apex height y (m)")
    handles = ([Line2D([], [], color=TREE, lw=0.8, marker=".", label=f"tree ({len(tree)} nodes)")] if tree else []) + [
               Line2D([], [], color=ROA, lw=1.0, label="region of attraction V ≤ 1"),
               Line2D([], [], color=ROA, ls="none", marker="+", ms=7, label="fixed points"),
               Line2D([], [], color=PATH, marker="o", ms=3.5, label="path (apex states)" if plan.found
                      else "path to the closest node"),
               Line2D([], [], color=START, ls="none", marker="s", label="start"),
               Line2D([], [], color=GOAL, ls="--", marker="*", label=f"goal, V ≤ {GOAL_V:g}")]
    if plan.closest is not None:
        handles.append(Line2D([], [], color="#d08a2a", ls="none", marker="X", label="closest node"))
    ax.legend(handles=handles, loc="upper left", fontsize=7, framealpha=0.9)
    ax.grid(alpha=0.25)


def plan_figure_png(plan: PlanResult, start=None, goal=None, dpi: int = 110, *, robot: Robot = PAPER) -> bytes:
    """The plan (left) and its controls per step (right), as PNG bytes; for `robot` (its ellipses and box)."""
    plt = _pyplot()
    request = getattr(plan, "request", None) or {}
    start = start or request.get("start") or (plan.steps[0].state if plan.steps else (0.0, 0.0))
    goal = goal or request.get("goal") or (0.0, 0.0)
    fig, (ax, axu) = plt.subplots(1, 2, figsize=(12, 4.8), gridspec_kw={"width_ratios": [1.7, 1]})
    draw_plan(ax, plan, start, goal, robot=robot)
    ax.set_title(f"plan {getattr(plan, 'id', '')}: ({start[0]:g}, {start[1]:g}) → ({goal[0]:g}, {goal[1]:g}), "
                 f"{plan.status}, {plan.n_steps} steps ({plan.planner}, policy {plan.policy_id})", fontsize=9)
    draw_controls(axu, plan)
    return png_of(fig, dpi)


def draw_controls(axu, plan) -> None:
    """The plan's controls per step on `axu`: theta, and P_c, P_r on a twin axis (kN); the plan's message when it
    has no steps. The flat and the terrain plan figures share it."""
    k = np.arange(1, len(plan.steps) + 1)
    if len(k):
        u = np.array([s.control for s in plan.steps])
        axu.plot(k, u[:, 0], "o-", color="black", label="θ (rad)")
        axu.set_ylabel("foot angle θ (rad)")
        ax2 = axu.twinx()
        ax2.bar(k - 0.15, u[:, 1] / 1000, width=0.3, color=ROA, alpha=0.7, label="P_c (kN)")
        ax2.bar(k + 0.15, u[:, 2] / 1000, width=0.3, color="#d08a2a", alpha=0.7, label="P_r (kN)")
        ax2.set_ylabel("actuator force (kN)")
        ax2.legend(loc="upper right", fontsize=7)
        axu.legend(loc="upper left", fontsize=7)
        axu.set_xticks(k)
    else:
        axu.text(0.5, 0.5, "no steps: " + plan.message, ha="center", va="center", wrap=True, fontsize=8,
                 transform=axu.transAxes)
    axu.set_xlabel("step")
    axu.set_title("controls per step", fontsize=9)


def png_of(fig, dpi: int) -> bytes:
    """The figure laid out and encoded as PNG, then closed."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    _pyplot().close(fig)
    return buf.getvalue()
