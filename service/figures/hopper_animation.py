"""The hopper (body, leg, foot) drawn frame by frame as an animated GIF: the renderer the flat-ground animation
(execution_figure.animation_gif) and the terrain one (terrain_animation.py) share. A frame is where the body and
the foot are and what to write over it; the ground is drawn by the caller's function (flat ground: a line; a
terrain: its segments).

Drawn with Pillow straight onto each frame (a few primitives; about a millisecond a frame, where redrawing a
matplotlib figure per frame took 65 ms), the trail growing by one point a frame."""

from __future__ import annotations

import io
from dataclasses import dataclass
from typing import Callable

import numpy as np

#: The trail shows the last this many positions (what a 5.6 m wide view holds at the paper's speeds):
#: each frame draws a bounded line, so an animation costs time linear in its frames.
TRAIL_POINTS = 60
#: The animation's few colours, as a palette (frames drawn in it need no quantising: that was most of the time).
WHITE, GREY, TRAIL, LEG, BODY, TEXT = range(6)
PALETTE = [255, 255, 255, 77, 77, 77, 150, 175, 215, 51, 51, 51, 59, 110, 168, 0, 0, 0]
#: The most frames an animation has (a trial of 30 steps has about 550 at 20 fps): its cost is linear in them.
MAX_FRAMES = 240
#: Pixels per metre, the frame's size and the strip under the ground line (its metre marks).
SCALE, SIZE, MARGIN = 100.0, (640, 280), 24


@dataclass(frozen=True, slots=True)
class Frame:
    body: tuple[float, float]  # world (x, y)
    foot: tuple[float, float] | None  # the toe on the ground; None in flight (the leg held at theta)
    theta: float
    label: str
    mark: tuple[float, float] | None = None  # where a step failed: a cross in the palette's colour 7


def capped(frames: list, fps: float) -> tuple[list, float]:
    """A long trial: every k-th frame, shown k times as long (the same real time), at most MAX_FRAMES."""
    if len(frames) > MAX_FRAMES:
        k = -(-len(frames) // MAX_FRAMES)
        frames, fps = frames[::k], fps / k
    return frames, fps


def metre_marks(d, px, bx: float, ground: float) -> None:
    """Marks under the ground line, one a metre: the forward motion."""
    for metre in range(int(bx - 4), int(bx + 5)):
        d.line([(px(metre), ground), (px(metre), ground + 6)], fill=GREY, width=1)
        d.text((px(metre) - 4, ground + 8), f"{metre}", fill=GREY)


def flat_ground(d, px, py, bx: float, ground: float) -> None:
    d.line([(0, ground), (SIZE[0], ground)], fill=GREY, width=3)
    metre_marks(d, px, bx, ground)


GroundDrawer = Callable[..., None]


def gif_of(frames: list[Frame], fps: float, title: str, l0: float, *, draw_ground: GroundDrawer = flat_ground,
           palette: list[int] = PALETTE, height: int = SIZE[1], y_floor: float = 0.0) -> bytes:
    """The frames as a looping GIF, the camera following the body; y_floor: the height drawn on the ground line
    (MARGIN pixels above the bottom), draw_ground(d, px, py, bx, ground) the ground under the frame."""
    from PIL import Image, ImageDraw

    width = SIZE[0]
    ground = height - MARGIN
    trail: list[tuple[float, float]] = []
    images = []
    for f in frames:
        bx, by = f.body
        px = lambda x: width / 2 + (x - bx) * SCALE  # the camera follows the hopper
        py = lambda y: ground - (y - y_floor) * SCALE
        img = Image.new("P", (width, height), WHITE)
        img.putpalette(palette)
        d = ImageDraw.Draw(img)
        draw_ground(d, px, py, bx, ground)
        trail.append((bx, by))
        seen = [(px(x), py(y)) for x, y in trail[-TRAIL_POINTS:]]  # the part the camera still shows
        if len(seen) > 1:
            d.line(seen, fill=TRAIL, width=1)
        if f.foot is not None:
            foot = (px(f.foot[0]), py(f.foot[1]))
        else:  # in flight the leg waits at its touchdown angle
            foot = (px(bx + l0 * np.sin(f.theta)), py(by - l0 * np.cos(f.theta)))
        body = (px(bx), py(by))
        d.line([body, foot], fill=LEG, width=4)
        d.polygon([(foot[0] - 6, foot[1] + 4), (foot[0] + 6, foot[1] + 4), (foot[0], foot[1] - 6)], fill=LEG)
        radius = 0.12 * SCALE
        d.ellipse([body[0] - radius, body[1] - radius, body[0] + radius, body[1] + radius], fill=BODY)
        if f.mark is not None:
            x, y = px(f.mark[0]), py(f.mark[1])
            for dx in (-9, 9):
                d.line([(x - dx, y - 9), (x + dx, y + 9)], fill=7, width=3)
        d.text((8, 8), title, fill=TEXT)
        d.text((8, 24), f.label, fill=TEXT)
        images.append(img)
    buf = io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
    return buf.getvalue()
