"""Figures of an execution, for a person: how V decayed step by step against the funnel bound,
where the trials' apex states went over the plan's regions of attraction, and the hopper itself
(body, leg, foot) through one trial, as an animated GIF."""

from __future__ import annotations

import io
import os
import tempfile

import numpy as np

from service.planning.execution import Trial
from service.figures.plan_figure import GOAL, PATH, ROA, _pyplot, draw_plan
from service.planning.goal import GOAL_V
from service.planning.result import PlanResult
from workers.model import DEFAULT_PARAMS, HopperParams, OrbitalLyapunov


def execution_figure_png(plan: PlanResult, start, goal, trials: list[Trial], title: str = "",
                         lyapunov: OrbitalLyapunov = OrbitalLyapunov(), dpi: int = 100) -> bytes:
    plt = _pyplot()
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(16, 4.8), gridspec_kw={"width_ratios": [1, 1.5, 1]})
    bound = 1.0 - lyapunov.alpha
    failed = [t for t in trials if not t.success]
    for t in trials:
        colour = "#b03030" if not t.success else "#3b6ea8"
        ratios = [(i + 1, r.v_next / r.v_before) for i, r in enumerate(t.records) if r.v_next is not None and r.v_before > 0]
        if ratios:
            k, v = zip(*ratios)
            a1.plot(k, v, "-", color=colour, alpha=0.25 if t.success else 0.6, lw=0.8)
            a1.plot(k, v, ".", color=colour, alpha=0.5, ms=3)
    a1.axhline(bound, color="black", ls="--", lw=1.2, label=f"funnel bound: V_k+1 ≤ (1 − α) V_k, 1 − α = {bound:g}")
    a1.set_yscale("log")
    a1.set_xlabel("step")
    a1.set_ylabel("V(x_k+1; x_fixed) / V(x_k; x_fixed)")
    a1.set_title("decay per step (blue: trials that succeeded, red: the others)", fontsize=9)
    a1.legend(fontsize=7, loc="upper left")
    a1.grid(alpha=0.25, which="both")
    draw_plan(a2, plan, start, goal, lyapunov)
    pts = np.array([r.state for t in trials for r in t.records])
    if len(pts):
        a2.plot(pts[:, 0], pts[:, 1], ".", color="#d08a2a", ms=2.5, alpha=0.5, zorder=6, label="trials' apex states")
    ends = np.array([t.records[-1].next_state for t in trials if t.records and t.records[-1].next_state])
    if len(ends):
        a2.plot(ends[:, 0], ends[:, 1], "x", color=PATH, ms=4, alpha=0.6, zorder=6)
    thrown = np.array([t.end_state for t in trials if t.end_state is not None])
    if len(thrown):  # where a push left the valid states: the trial ended there (before any step, for some)
        a2.plot(thrown[:, 0], thrown[:, 1], "v", color="#b03030", ms=5, zorder=7,
                label=f"pushed out of the valid states ({len(thrown)} trials)")
        a2.legend(fontsize=7, loc="best")
    a2.set_title("apex states of every trial over the plan's regions of attraction", fontsize=9)
    at_start = 0
    for t in trials:
        v = [lyapunov.at(start, goal)] + [r.v_goal for r in t.records if r.v_goal is not None]
        a3.plot(range(len(v)), v, "-", color="#b03030" if not t.success else ROA, alpha=0.3, lw=0.8)
        if not t.records:  # ended before its first step (its reason: the push at the start)
            at_start += 1
    if at_start:
        a3.plot([0], [lyapunov.at(start, goal)], "v", color="#b03030", ms=6,
                label=f"{at_start} trials ended before their first step")
    a3.axhline(GOAL_V, color=GOAL, ls="--", lw=1.2, label=f"goal region V ≤ {GOAL_V:g}")
    a3.set_yscale("log")
    a3.set_xlabel("step (the plan's, then the holding ones)")
    a3.set_ylabel("V(x; x_goal)")
    a3.set_title(f"distance to the goal: {len(trials) - len(failed)} of {len(trials)} reached it at the plan's end",
                 fontsize=9)
    a3.legend(fontsize=7)
    a3.grid(alpha=0.25, which="both")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def animation_gif(trial: Trial, start, params: HopperParams = DEFAULT_PARAMS, fps: float = 20.0,
                  title: str = "") -> bytes:
    """The hopper (body, leg, foot) through one executed trial, as the authors' video shows it. A trial
    that ended before its first step is one still frame at its start apex, with the reason."""
    import matplotlib.animation as animation

    from workers.model.trajectory import step_motion

    plt = _pyplot()
    frames, x0 = [], 0.0
    for k, r in enumerate(trial.records):
        motion = step_motion(x0, r.state, r.control, params, fps=fps)
        if motion is None:
            break
        for i in range(len(motion.t)):
            frames.append((k, motion.body[i], motion.foot_x[i], motion.theta, r))
        x0 = motion.next_apex_x
    still = not frames
    if still:  # no step was taken: the hopper at its apex, the leg at rest, the reason written over it
        frames.append((-1, (0.0, float(start[1])), np.nan, 0.0, None))
    fig, ax = plt.subplots(figsize=(8, 3.4))
    ax.set_ylim(-0.05, 2.3)
    ax.set_aspect("equal")
    ax.axhline(0.0, color="0.3", lw=2)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("height (m)")
    (leg,) = ax.plot([], [], "-", color="0.2", lw=2.5)
    (body,) = ax.plot([], [], "o", color="#3b6ea8", ms=14)
    (foot,) = ax.plot([], [], "^", color="0.2", ms=7)
    (trail,) = ax.plot([], [], "-", color="#3b6ea8", lw=0.6, alpha=0.5)
    label = ax.text(0.01, 0.95, "", transform=ax.transAxes, fontsize=8, va="top")
    ax.set_title(title, fontsize=9)
    l0 = params.l0
    trail_x, trail_y = [], []

    def draw(i):
        if i == 0:  # the writer may draw frame 0 more than once
            trail_x.clear()
            trail_y.clear()
        k, (bx, by), fx, theta, r = frames[i]
        if np.isfinite(fx):
            leg.set_data([bx, fx], [by, 0.0])
            foot.set_data([fx], [0.0])
        else:  # in flight the leg waits at its touchdown angle
            ex, ey = bx + l0 * np.sin(theta), by - l0 * np.cos(theta)
            leg.set_data([bx, ex], [by, ey])
            foot.set_data([ex], [ey])
        body.set_data([bx], [by])
        ax.set_xlim(bx - 2.8, bx + 2.8)  # the camera follows the hopper
        trail_x.append(bx)  # drawn incrementally: one point per frame, not the whole trail again
        trail_y.append(by)
        trail.set_data(trail_x, trail_y)
        if r is None:
            label.set_text(f"ended before its first step: {trial.reason}")
        else:
            label.set_text(f"step {k + 1} ({r.phase}): θ = {r.control[0]:.3f} rad, P_c = {r.control[1]:.0f} N, "
                           f"P_r = {r.control[2]:.0f} N; pushed by ({r.push[0]:+.2f}, {r.push[1]:+.3f})")
        return leg, body, foot, trail, label

    anim = animation.FuncAnimation(fig, draw, frames=len(frames), blit=False)
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "trial.gif")
        anim.save(path, writer=animation.PillowWriter(fps=fps), dpi=80)
        plt.close(fig)
        with open(path, "rb") as f:
            return f.read()
