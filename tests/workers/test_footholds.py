"""The admissible touchdown angles against brute force: the descent itself over a fine grid of angles, its foothold's
distance to the edges of its segment computed here from the segments, not by workers.footholds."""

import numpy as np
import pytest

from workers.footholds import IV_HI, IV_LO, IV_SEGMENT, Footholds
from workers.model import terrain_courses as tc
from workers.model.descent import DescentStatus, descend
from workers.model.terrain import Terrain

MARGIN = 0.02
BOUNDS = (-0.5, 1.0)
FINE = np.linspace(*BOUNDS, 6001)  # 2.5e-4 rad apart


def brute_force(terrain: Terrain, state, margin=MARGIN):
    """Per fine angle: the segment an admissible touchdown lands on, -1 otherwise. An edge is an end of a segment
    where no touching segment continues it at the same height."""
    segs = terrain.segments
    out = np.full(len(FINE), -1)
    for j, th in enumerate(FINE):
        d = descend(terrain, state, th)
        if d.status != DescentStatus.TOUCHDOWN:
            continue
        a, b, h = segs[d.segment]
        continues_left = any(e == a and abs(hh - h) < 1e-9 for _, e, hh in segs)
        continues_right = any(s == b and abs(hh - h) < 1e-9 for s, _, hh in segs)
        if (continues_left or d.x - a >= margin) and (continues_right or b - d.x >= margin):
            out[j] = d.segment
    return out


def runs(labels):
    """(first index, last index, label) of each run of equal labels >= 0."""
    out, start = [], None
    for j, lab in enumerate(list(labels) + [-2]):
        if start is not None and lab != labels[start]:
            if labels[start] >= 0:
                out.append((start, j - 1, labels[start]))
            start = None
        if start is None and lab >= -1:
            start = j
    return out


CASES = [
    ("stairs up 0.1", tc.stairs(step_height=0.1, direction="up"), (2.3, 2.0, 1.3)),
    ("stairs down 0.2", tc.stairs(step_height=0.2, direction="down"), (2.6, 2.5, 1.25)),
    ("stones gap 0.3", tc.stepping_stones(gap=0.3, seed=3), (2.5, 2.0, 1.35)),
    ("stones gap 0.5, heights", tc.stepping_stones(gap=0.5, height_sigma=0.05, seed=1), (4.1, 3.0, 1.4)),
    ("rough 0.05", tc.rough(sigma=0.05, seed=2), (5.0, 2.0, 1.3)),
    ("backwards on rough", tc.rough(sigma=0.1, seed=4), (6.0, -1.0, 1.4)),
    ("same heights touching", Terrain(((-2, 0.3, 0.0), (0.3, 0.8, 0.0), (1.0, 3.0, 0.1))), (0.0, 2.0, 1.3)),
]


@pytest.mark.parametrize("name,terrain,state", CASES, ids=[c[0] for c in CASES])
def test_the_admissible_intervals_are_the_brute_force_runs(name, terrain, state):
    truth = brute_force(terrain, state)
    iv = Footholds(terrain, MARGIN, BOUNDS).intervals(state)
    assert len(iv) and (truth >= 0).any()
    # every fine angle inside an interval is admissible on that interval's segment
    for lo, hi, seg, _ in iv:
        inside = (FINE >= lo) & (FINE <= hi)
        assert (truth[inside] == seg).all(), (lo, hi, seg)
    # every run of the brute force wider than the coarse grid's spacing is one interval, to the fine spacing
    spacing, fine = (BOUNDS[1] - BOUNDS[0]) / 150, FINE[1] - FINE[0]
    for i0, i1, seg in runs(truth):
        if FINE[i1] - FINE[i0] < 2 * spacing:
            continue
        match = [r for r in iv if r[IV_SEGMENT] == seg and r[IV_LO] <= FINE[i0] + fine and r[IV_HI] >= FINE[i1] - fine]
        assert len(match) == 1, (FINE[i0], FINE[i1], seg, iv)
        lo, hi = match[0][IV_LO], match[0][IV_HI]
        assert FINE[i0] - fine <= lo and hi <= FINE[i1] + fine  # the interval ends where the run does
    # the measure agrees to a few fine steps per interval
    assert abs(np.sum(iv[:, IV_HI] - iv[:, IV_LO]) - fine * (truth >= 0).sum()) < 2 * fine * (len(iv) + 1) + \
        sum(FINE[i1] - FINE[i0] + fine for i0, i1, _ in runs(truth) if FINE[i1] - FINE[i0] < 2 * spacing)


def test_the_margin_narrows_the_intervals_and_a_batch_is_row_by_row():
    terrain = tc.stepping_stones(gap=0.3, seed=3)
    state = (2.5, 2.0, 1.35)
    wide = Footholds(terrain, 0.0, BOUNDS).intervals(state)
    narrow = Footholds(terrain, 0.1, BOUNDS).intervals(state)
    assert np.sum(narrow[:, 1] - narrow[:, 0]) < np.sum(wide[:, 1] - wide[:, 0]) - 0.05
    fh = Footholds(terrain, MARGIN, BOUNDS)
    states = np.array([state, (3.0, 2.2, 1.3), (10.0, 1.5, 1.5), (50.0, 2.0, 1.3)])  # the last beyond the course
    res, counts = fh.intervals_batch(states)
    for r, s in enumerate(states):
        assert np.array_equal(res[r, :counts[r]], fh.intervals(s))
    assert counts[-1] == 0


def test_the_margin_is_checked():
    with pytest.raises(ValueError, match="margin"):
        Footholds(tc.rough(), -0.1, BOUNDS)
