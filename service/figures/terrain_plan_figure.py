"""A plan made on a terrain (issue 32) drawn as the body goes over the ground: X against height, the terrain's
segments filled (a gap is no fill), the body's flight arcs, every foothold and the leg at touchdown; and its controls
per step beside it, as the flat plan's figure.

The arcs are ballistic (the flight phase is, exactly): from each apex (X, xdot, Y) down to the touchdown, where the
body stands l0 from the foothold along the held angle theta, and from the take-off up to the next apex, drawn back
from that apex down to the touchdown's height (the stance between them, a dashed line, is not the spring's path:
the figure shows where the feet go, not the stance). Apex arcs of an execution's trials: the same drawing per trial.
"""

from __future__ import annotations

import math

import numpy as np

from service.figures.plan_figure import (
    GOAL,
    PATH,
    ROA,
    START,
    _pyplot,
    draw_controls,
    png_of,
)
from workers.model.robot import PAPER, Robot

GROUND, FOOT, LEG = "#b9a27c", "#b03030", "0.45"


def flight_arc(X: float, xdot: float, Y: float, y_end: float, g: float, *, backwards: bool = False,
               n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """The ballistic flight from the apex (X, xdot, Y) to height y_end (X + xdot t, Y - g t^2 / 2); backwards: the
    flight that rises to that apex from height y_end (t negative). An apex below y_end gives the apex alone."""
    t_end = math.sqrt(2.0 * max(Y - y_end, 0.0) / g)
    t = np.linspace(0.0, -t_end if backwards else t_end, n)
    return X + xdot * t, Y - 0.5 * g * t * t


def segments_within(terrain, x_lo: float, x_hi: float) -> list[tuple[float, float, float]]:
    """The segments that meet [x_lo, x_hi], clipped to it: what a view of that span draws (a gap: nothing)."""
    return [(max(a, x_lo), min(b, x_hi), h) for a, b, h in terrain.segments if not (b < x_lo or a > x_hi)]


def draw_terrain(ax, terrain, x_lo: float, x_hi: float, floor: float) -> None:
    """The segments within [x_lo, x_hi], each a filled block from `floor` up to its height."""
    for a, b, h in segments_within(terrain, x_lo, x_hi):
        ax.fill_between([a, b], [floor, floor], [h, h], color=GROUND, alpha=0.85, lw=0, zorder=1)
        ax.plot([a, b], [h, h], color="#6e5a3a", lw=1.0, zorder=2)


def draw_steps(ax, steps, robot: Robot, *, color=PATH, lw: float = 1.3, alpha: float = 1.0, legs: bool = True,
               footholds: bool = True) -> None:
    """Steps with (apex (X, xdot, Y), control, foothold (x, h), next apex): their descents, stances and ascents."""
    g, l0 = robot.params.g, robot.params.l0
    for apex, control, foothold, nxt in steps:
        X, xdot, Y = apex
        if foothold is None:  # the step failed in its descent: its flight until below the leg's reach
            xs, ys = flight_arc(X, xdot, Y, Y - l0, g)
            ax.plot(xs, ys, color=color, lw=lw, alpha=alpha, ls=":", zorder=4)
            continue
        fx, fh = foothold
        theta = float(control[0])
        y_td = fh + l0 * math.cos(theta)  # the body at touchdown: l0 from the toe along theta
        xs, ys = flight_arc(X, xdot, Y, y_td, g)
        ax.plot(xs, ys, color=color, lw=lw, alpha=alpha, zorder=4)
        if legs:
            ax.plot([xs[-1], fx], [ys[-1], fh], color=LEG, lw=0.8, alpha=alpha, zorder=3)
        if footholds:
            ax.plot(fx, fh, "v", color=FOOT, ms=5, alpha=alpha, zorder=5)
        if nxt is not None:
            bx, by = flight_arc(*nxt, y_td, g, backwards=True)
            ax.plot([xs[-1], bx[-1]], [ys[-1], by[-1]], color=color, lw=0.7, ls="--", alpha=alpha, zorder=4)
            ax.plot(bx, by, color=color, lw=lw, alpha=alpha, zorder=4)


def _plan_steps(plan):
    return [(s.state, s.control, s.foothold, s.next_state) for s in plan.steps]


def _extent(points, terrain, goal_x):
    xs = [p[0] for p in points] + ([goal_x] if goal_x is not None else [])
    x_lo, x_hi = min(xs) - 0.5, max(xs) + 0.8
    hs = [h for a, b, h in terrain.segments if b >= x_lo and a <= x_hi] or [0.0]
    return x_lo, x_hi, min(hs) - 0.25


def terrain_plan_figure_png(plan, terrain, dpi: int = 110, *, robot: Robot = PAPER) -> bytes:
    """A terrain plan (TerrainPlanOutcome: its request's start, goal and goal_x) over `terrain` (left) and its
    controls per step (right), as PNG bytes."""
    plt = _pyplot()
    request = getattr(plan, "request", None) or {}
    start = tuple(request.get("start") or (plan.steps[0].state if plan.steps else (0.0, 0.0, robot.params.l0)))
    goal, goal_x = request.get("goal") or (0.0, 0.0), plan.goal_x
    fig, (ax, axu) = plt.subplots(1, 2, figsize=(13, 4.8), gridspec_kw={"width_ratios": [2.2, 1]})
    steps = _plan_steps(plan)
    points = [start] + [s.next_state for s in plan.steps] + [s.foothold for s in plan.steps]
    x_lo, x_hi, floor = _extent(points, terrain, goal_x)
    draw_terrain(ax, terrain, x_lo, x_hi, floor)
    draw_steps(ax, steps, robot)
    apexes = np.array([start] + [s.next_state for s in plan.steps])
    ax.plot(apexes[:, 0], apexes[:, 2], "o", color=PATH, ms=3.5, zorder=6)
    for k, (X, _, Y) in enumerate(apexes[1:], 1):
        ax.annotate(str(k), (X, Y), textcoords="offset points", xytext=(3, 4), fontsize=7, zorder=7)
    ax.plot(start[0], start[2], "s", color=START, ms=8, zorder=7)
    if goal_x is not None:
        ax.axvline(goal_x, color=GOAL, ls="--", lw=1.0, zorder=2)
    ax.set_xlim(x_lo, x_hi)
    top = max(float(apexes[:, 2].max()), robot.params.l0) + 0.15
    ax.set_ylim(floor, top)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("height (m)")
    ax.set_title(f"plan {getattr(plan, 'id', '')} on {plan.terrain or 'a terrain'}: from X = {start[0]:g} to the gait "
                 f"({goal[0]:g}, {goal[1]:g})" + (f" beyond X = {goal_x:g}" if goal_x is not None else "") +
                 f", {plan.status}, {plan.n_steps} steps ({plan.planner})", fontsize=9)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color=GROUND, label="ground (no fill: a gap)"),
               Line2D([], [], color=PATH, lw=1.3, marker="o", ms=3.5, label="body: flight arcs and apexes"),
               Line2D([], [], color=FOOT, ls="none", marker="v", label="footholds"),
               Line2D([], [], color=START, ls="none", marker="s", label="start")]
    if goal_x is not None:
        handles.append(Line2D([], [], color=GOAL, ls="--", label="goal position"))
    # below the axes: inside them it covered the start marker (the trial's)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=len(handles), fontsize=7)
    ax.grid(alpha=0.25)
    draw_controls(axu, plan)
    return png_of(fig, dpi)


def _trial_steps(trial):
    return [(r.apex, r.control, r.foothold, r.next_apex) for r in trial.records]


def terrain_execution_figure_png(plan, terrain, trials, title: str = "", dpi: int = 100, *,
                                 robot: Robot = PAPER) -> bytes:
    """An execution of a terrain plan: every trial's flight arcs and footholds over the terrain (blue: reached the
    goal, red: the others, each failed step's apex crossed), the plan's own arcs beneath (grey); beside it the trials
    by how they ended (PNG bytes)."""
    plt = _pyplot()
    fig, (ax, axf) = plt.subplots(1, 2, figsize=(15, 4.8), gridspec_kw={"width_ratios": [3, 1]})
    points = [s.state for s in plan.steps] + [r.apex for t in trials for r in t.records]
    points += [r.foothold for t in trials for r in t.records if r.foothold is not None]
    x_lo, x_hi, floor = _extent(points or [(0.0, 0.0, 0.0)], terrain, plan.goal_x)
    draw_terrain(ax, terrain, x_lo, x_hi, floor)
    draw_steps(ax, _plan_steps(plan), robot, color="0.6", lw=2.2, legs=False, footholds=False)
    alpha = max(0.15, min(0.8, 4.0 / max(len(trials), 1)))
    for t in trials:
        colour = ROA if t.success else FOOT
        draw_steps(ax, _trial_steps(t), robot, color=colour, lw=0.9, alpha=alpha, legs=False)
        failed = t.records[-1] if t.records and t.records[-1].next_apex is None and t.failure else None
        if failed is not None:
            ax.plot(failed.apex[0], failed.apex[2], "x", color=FOOT, ms=7, mew=1.5, zorder=7)
    if plan.goal_x is not None:
        ax.axvline(plan.goal_x, color=GOAL, ls="--", lw=1.0, zorder=2)
    tops = [p[2] for p in points if len(p) == 3]
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(floor, max(tops + [robot.params.l0]) + 0.15)
    ax.set_xlabel("X (m)")
    ax.set_ylabel("height (m)")
    ax.set_title(title, fontsize=9)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color=GROUND, label="ground"), Line2D([], [], color="0.6", lw=2.2, label="the plan"),
               Line2D([], [], color=ROA, label="trials that reached the goal"),
               Line2D([], [], color=FOOT, label="the others"),
               Line2D([], [], color=FOOT, ls="none", marker="v", label="footholds"),
               Line2D([], [], color=FOOT, ls="none", marker="x", label="a failed step's apex")]
    if plan.goal_x is not None:
        handles.append(Line2D([], [], color=GOAL, ls="--", label="goal position"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=4, fontsize=7)
    ax.grid(alpha=0.25)
    ends: dict[str, int] = {}
    for t in trials:
        # a push's failure was stored as null before it had its name
        key = "reached the goal" if t.success else (t.failure or ("pushed out of the valid states"
                                                                  if t.reason.startswith("pushed") else "other"))
        ends[key] = ends.get(key, 0) + 1
    names = sorted(ends, key=lambda k: (k != "reached the goal", k))
    axf.barh(names, [ends[k] for k in names], color=[ROA if k == "reached the goal" else FOOT for k in names])
    axf.invert_yaxis()
    axf.set_xlabel("trials")
    axf.set_title("how the trials ended", fontsize=9)
    return png_of(fig, dpi)
