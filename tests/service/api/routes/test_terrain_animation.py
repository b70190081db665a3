"""GET /executions/{id}/animation.gif of an execution on a terrain (issue 32): the hopper walks the terrain. Read
back pixel by pixel: the ground drawn under the first frame is the stairs' own profile at 100 px per metre (the
truth: the preset's segments and the trial's first apex, where the camera stands), the frames move, and a tripped
trial's last frame crosses the toe at a riser's face."""

import io

import numpy as np
import pytest
from PIL import Image, ImageSequence

from service.figures.terrain_plan_figure import FOOT, GROUND
from workers.model import terrain_courses

STAIRS = terrain_courses.PRESETS["stairs"]
PX_PER_M, WIDTH = 100.0, 640


def rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)])


def frames_of(gif: bytes) -> list[np.ndarray]:
    return [np.array(f.convert("RGB")) for f in ImageSequence.Iterator(Image.open(io.BytesIO(gif)))]


def ground_tops(frame: np.ndarray) -> np.ndarray:
    """Per pixel column the row of its highest ground-filled pixel (-1: no ground in that column, a gap)."""
    filled = (frame == rgb(GROUND)).all(axis=2)
    return np.where(filled.any(axis=0), filled.argmax(axis=0), -1)


@pytest.fixture
def stairs_plan(client, trained):
    plan = client.post("/plan", json={"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": "stairs",
                                      "goal_x": 5.0, "seed": 1}).json()
    assert plan["found"], plan
    return plan


def _execution(client, plan, **body):
    r = client.post(f"/plans/{plan['id']}/executions", json={"plant": "fast", **body})
    assert r.status_code == 201, r.text
    return r.json()


def test_the_animation_walks_the_stairs_profile(client, stairs_plan):
    ex = _execution(client, stairs_plan, trials=1, controller="online-foothold")
    gif = client.get(f"/executions/{ex['id']}/animation.gif")
    assert gif.status_code == 200 and gif.headers["content-type"] == "image/gif" and gif.content[:6] == b"GIF89a"
    frames = frames_of(gif.content)
    assert len(frames) > 20 and frames[0].shape[1] == WIDTH
    assert sum(not np.array_equal(a, b) for a, b in zip(frames, frames[1:])) > len(frames) // 2  # it moves
    X0 = ex["trials"][0]["records"][0]["apex"][0]
    tops = ground_tops(frames[0])
    cols = np.arange(WIDTH)
    xs = X0 + (cols + 0.5 - WIDTH / 2) / PX_PER_M  # the world x at each column's centre, the camera on X0
    edges = np.array([e for a, b, _ in STAIRS.segments for e in (a, b)])
    inside = [c for c in cols if np.abs(edges - xs[c]).min() > 0.03 and STAIRS.is_ground(xs[c])]
    heights = np.array([STAIRS.height_at(xs[c]) for c in inside])
    assert np.ptp(heights) >= 0.2  # the view holds stairs, not only the run-up
    ref = inside[int(np.argmin(heights))]
    want = tops[ref] - (heights - heights.min()) * PX_PER_M  # rows count down: higher ground, a smaller row
    assert np.abs(tops[inside] - want).max() <= 1.0
    assert (tops[[c for c in cols if not STAIRS.is_ground(xs[c])]] == -1).all()


def test_a_tripped_trial_is_crossed_at_the_riser(client, stairs_plan):
    ex = _execution(client, stairs_plan, trials=2, push_sigma=0.3, controller="policy-blind")  # it trips (the REST test)
    assert {t["failure"] for t in ex["trials"]} == {"tripped"}
    frames = frames_of(client.get(f"/executions/{ex['id']}/animation.gif", params={"trial": 1}).content)
    red = lambda f: (f == rgb(FOOT)).all(axis=2)
    assert not red(frames[0]).any() and red(frames[-1]).sum() > 20
    centre = np.nonzero(red(frames[-1]))[1].mean()
    # the ground of the frame before the cross was drawn (the same camera: the same ground away from the cross)
    tops = ground_tops(next(f for f in reversed(frames) if not red(f).any()))
    away = np.abs(np.arange(WIDTH) - centre) > 15
    assert np.array_equal(tops[away], ground_tops(frames[-1])[away])
    risers = [c for c in range(WIDTH - 1) if tops[c] >= 0 and 0 <= tops[c + 1] < tops[c] - 5]  # ground rising
    assert risers and min(abs(c + 0.5 - centre) for c in risers) <= 3


def test_a_flat_executions_animation_has_no_terrain(client, trained):
    p = client.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3], "seed": 1, "planner": "rrt-robust"}).json()
    ex = _execution(client, p, trials=1)
    frames = frames_of(client.get(f"/executions/{ex['id']}/animation.gif").content)
    assert frames[0].shape == (280, WIDTH, 3) and not any((f == rgb(GROUND)).all(axis=2).any() for f in frames)
