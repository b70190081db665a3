"""The hopper through one trial of an execution on a terrain (issue 32), as an animated GIF: the terrain's segments
under it (filled as the execution figure fills them; a gap is no fill), the body and leg moving over them, the foot
on each foothold through its stance, and a failed step shown where it failed: the toe's descent up to the face it
tripped on or the gap it missed, crossed there, its reason written over it.

Each step is drawn from its record: from its apex (X, xdot, Y) the paper's step on its foothold (x, h) in
coordinates relative to it (workers.model.trajectory.step_motion from the apex height Y - h, raised by h: the
terrain step's own definition); a step whose toe did not land, its descent (workers.model.descent) to the event."""

from __future__ import annotations

import numpy as np

from service.figures.execution_figure import step_label
from service.figures.hopper_animation import GREY, MARGIN, PALETTE, SCALE, SIZE, Frame, capped, gif_of, metre_marks
from service.figures.terrain_plan_figure import FOOT, GROUND, segments_within
from workers.model.descent import DescentStatus, descend
from workers.model.robot import PAPER, Robot

#: The palette's colours after the flat animation's six: the ground's fill (6) and a failure's cross (7).
GROUND_FILL, FAILED = 6, 7
TERRAIN_PALETTE = PALETTE + [int(c[i:i + 2], 16) for c in (GROUND, FOOT) for i in (1, 3, 5)]
#: Half the frame's width in metres, and the tallest frame (pixels) a course's heights may ask for.
HALF_VIEW, MAX_HEIGHT = SIZE[0] / 2 / SCALE, 560


def _descent_frames(r, terrain, params, fps: float, k: int) -> list[Frame]:
    """A step whose toe did not land: its flight with the leg held, to the moment it tripped or missed, held a
    second there with the cross on the toe."""
    X, xdot, Y = r.apex
    theta = float(r.control[0])
    out = descend(terrain, r.apex, theta, params)
    label = step_label(k, r)
    if out.status not in (DescentStatus.TRIPPED, DescentStatus.MISSED, DescentStatus.OFF_END):  # failed: to l0
        t_end, mark = float(np.sqrt(2.0 * params.l0 / params.g)), None
    else:
        t_end, mark = out.time, (out.x, out.height)
        label = f"{label}\n{out.status.reason} at X = {out.x:.2f} m"
    ts = list(np.arange(0.0, t_end, 1.0 / fps)) + [t_end]
    frames = [Frame((X + xdot * t, Y - 0.5 * params.g * t * t), None, theta, label) for t in ts]
    return frames + [Frame(frames[-1].body, None, theta, label, mark)] * max(1, round(fps))


def trial_frames(trial, start, terrain, params, fps: float) -> list[Frame]:
    """The frames of the trial's steps (before the cap on their number)."""
    from workers.model.trajectory import step_motion

    frames: list[Frame] = []
    for k, r in enumerate(trial.records):
        if r.foothold is None:
            frames += _descent_frames(r, terrain, params, fps, k)
            break
        X, xdot, Y = r.apex
        fx, h = r.foothold
        motion = step_motion(X, (xdot, Y - h), r.control, params, fps=fps)
        if motion is None:
            break
        label = f"{step_label(k, r)}\nX = {X:.2f} m, foothold ({fx:.2f}, {h:.2f})"
        for i in range(len(motion.t)):
            x, y = motion.body[i]
            foot = motion.foot_x[i]
            frames.append(Frame((x, y + h), (foot, h) if np.isfinite(foot) else None, motion.theta, label))
    if not frames:  # no step was taken: the hopper at its start apex, the leg at rest, the reason over it
        return [Frame((float(start[0]), float(start[2])), None, 0.0, f"ended before its first step: {trial.reason}")]
    last = frames[-1]
    if not trial.success and last.mark is None:  # why it ended, held a second (a trip or a miss says it already)
        frames += [Frame(last.body, last.foot, last.theta, f"ended: {trial.reason or 'the goal gait not reached'}")
                   ] * max(1, round(fps))
    return frames


def terrain_animation_gif(trial, start, terrain, params=None, fps: float = 20.0, title: str = "", *,
                          robot: Robot = PAPER) -> bytes:
    """The hopper through one trial (TerrainTrial) over `terrain` from the start apex (X, xdot, Y); params: the
    plant's model (default the robot's). Every frame of a GIF has one size: its height fits the course's heights
    under the trial and the body's highest point (at most MAX_HEIGHT pixels: lower ground then sits on the floor)."""
    params = robot.params if params is None else params
    frames, fps = capped(trial_frames(trial, start, terrain, params, fps), fps)
    xs = [f.body[0] for f in frames]
    seen = segments_within(terrain, min(xs) - HALF_VIEW, max(xs) + HALF_VIEW)
    y_floor = min([h for _, _, h in seen] + [f.body[1] - params.l0 for f in frames]) - 0.15
    top = max(f.body[1] for f in frames) + 0.25
    y_floor = max(y_floor, top - (MAX_HEIGHT - MARGIN - 40) / SCALE)  # a tall course: the body kept in view
    height = int(min(MAX_HEIGHT, max(SIZE[1], (top - y_floor) * SCALE + MARGIN + 40)))

    def draw_ground(d, px, py, bx: float, ground: float) -> None:
        for a, b, h in segments_within(terrain, bx - HALF_VIEW, bx + HALF_VIEW):
            top_px = min(py(h), ground)
            d.rectangle([px(a), top_px, px(b), ground], fill=GROUND_FILL)
            d.line([(px(a), top_px), (px(b), top_px)], fill=GREY, width=3)
        metre_marks(d, px, bx, ground)

    return gif_of(frames, fps, title, params.l0, draw_ground=draw_ground, palette=TERRAIN_PALETTE, height=height,
                  y_floor=y_floor)
