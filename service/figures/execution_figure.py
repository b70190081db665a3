"""Figures of an execution, for a person: how V decayed step by step against the funnel bound,
where the trials' apex states went over the plan's regions of attraction, and the hopper itself
(body, leg, foot) through one trial, as an animated GIF."""

from __future__ import annotations

import io

import numpy as np

from service.planning.execution import Trial
from service.figures.hopper_animation import Frame, capped, gif_of
from service.figures.plan_figure import GOAL, PATH, ROA, _pyplot, draw_plan
from service.planning.goal import GOAL_V
from service.planning.result import PlanResult
from workers.model import HopperParams, OrbitalLyapunov
from workers.model.robot import PAPER, Robot


def execution_figure_png(plan: PlanResult, start, goal, trials: list[Trial], title: str = "",
                         lyapunov: OrbitalLyapunov | None = None, dpi: int = 100, *, robot: Robot = PAPER) -> bytes:
    lyapunov = robot.lyapunov() if lyapunov is None else lyapunov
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
    draw_plan(a2, plan, start, goal, lyapunov, robot=robot)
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


def step_label(k: int, r) -> str:
    """What a frame of step k (from 0) says of it: its control and the push before it."""
    return (f"step {k + 1} ({r.phase}): theta = {r.control[0]:.3f} rad, P_c = {r.control[1]:.0f} N, "
            f"P_r = {r.control[2]:.0f} N; pushed by ({r.push[0]:+.2f}, {r.push[1]:+.3f})")


def animation_gif(trial: Trial, start, params: HopperParams | None = None, fps: float = 20.0,
                  title: str = "", *, robot: Robot = PAPER) -> bytes:
    """The hopper (body, leg, foot) through one executed trial on flat ground, as the authors' video shows it
    (hopper_animation.gif_of draws it). A trial that ended before its first step is one still frame at its start
    apex, with the reason. params: the model the trial is drawn with (default the robot's)."""
    params = robot.params if params is None else params
    from workers.model.trajectory import step_motion

    frames, x0 = [], 0.0
    for k, r in enumerate(trial.records):
        motion = step_motion(x0, r.state, r.control, params, fps=fps)
        if motion is None:
            break
        label = step_label(k, r)
        for i in range(len(motion.t)):
            fx = motion.foot_x[i]
            frames.append(Frame(tuple(motion.body[i]), (fx, 0.0) if np.isfinite(fx) else None, motion.theta, label))
        x0 = motion.next_apex_x
    frames, fps = capped(frames, fps)
    if not frames:  # no step was taken: the hopper at its apex, the leg at rest, the reason written over it
        frames.append(Frame((0.0, float(start[1])), None, 0.0, f"ended before its first step: {trial.reason}"))
    return gif_of(frames, fps, title, params.l0)
