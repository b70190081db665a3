"""The terrain (workers/model/terrain.py): validation naming what is wrong, the queries; its courses
(workers/model/terrain_courses.py): the presets and the seeded generator."""

import math

import numpy as np
import pytest

from workers.model.terrain import FLAT_HALF_WIDTH, MAX_SEGMENTS, Terrain, TerrainError, flat
from workers.model.terrain_courses import (KINDS, PRESETS, RUN_OUT, RUN_UP_START, generate, mix, rough, stairs,
                                           stepping_stones)

BAD = [
    # (segments, the field named, words the message must hold)
    ([], "segments", "empty"),
    ("0 1 0", "segments", "must be a list"),
    ([[0, 1]], "segments[0]", "[x_start, x_end, height]"),
    ([[0, 1, 0], [1, 2, 0, 5]], "segments[1]", "[x_start, x_end, height]"),
    ([[0, 1, "high"]], "segments[0]", "height must be a number"),
    ([[0, True, 0]], "segments[0]", "x_end must be a number"),
    ([[-1, "5", 0]], "segments[0]", "x_end must be a number, got '5'"),  # not 5 m (a new user's trial: it was)
    ([[0, 1, math.nan]], "segments[0]", "height is not finite"),
    ([[0, math.inf, 0]], "segments[0]", "x_end is not finite"),
    ([[-math.inf, 1, 0]], "segments[0]", "x_start is not finite"),
    ([[0, 1, 0], [3, 2, 0]], "segments[1]", "reversed"),
    ([[0, 1, 0], [2, 2, 0]], "segments[1]", "empty"),
    ([[0, 2, 0], [1, 3, 0.1]], "segments[1]", "overlaps segments[0]"),
    ([[5, 7, 0], [0, 2, 0], [1.5, 3, 0.1]], "segments[2]", "overlaps segments[1]"),  # named in the order given
    ([[0, 1, 1e308]], "segments[0]", "height = 1e+308 m lies beyond ±1000 m"),  # COORD_LIMITS
    ([[0, 1e300, 0]], "segments[0]", "x_end = 1e+300 m lies beyond ±1e+06 m"),
    ([[-1.0000001e6, 0, 0]], "segments[0]", "x_start"),
    ([[0, 1, -1000.5]], "segments[0]", "height"),
]


def test_the_bounds_themselves_are_ground():
    """The limits are inclusive: flat's ends and a kilometre-high segment are terrains."""
    t = Terrain.from_segments([[-FLAT_HALF_WIDTH, 0, -1000.0], [0, FLAT_HALF_WIDTH, 1000.0]])
    assert t.x_range == (-FLAT_HALF_WIDTH, FLAT_HALF_WIDTH) and list(t.heights) == [-1000.0, 1000.0]


@pytest.mark.parametrize("segments,field,words", BAD, ids=[f"{b[1]}-{b[2]}" for b in BAD])
def test_bad_segments_are_named(segments, field, words):
    with pytest.raises(TerrainError) as e:
        Terrain.from_segments(segments)
    assert e.value.field == field
    assert words in e.value.message
    assert str(e.value).startswith(field)


def test_more_than_max_segments_is_refused():
    ok = [[i, i + 1, 0.0] for i in range(MAX_SEGMENTS)]
    assert len(Terrain.from_segments(ok)) == MAX_SEGMENTS
    with pytest.raises(TerrainError, match=f"{MAX_SEGMENTS + 1} segments, more than MAX_SEGMENTS") as e:
        Terrain.from_segments(ok + [[MAX_SEGMENTS, MAX_SEGMENTS + 1, 0.0]])
    assert e.value.field == "segments"


def test_from_dict_refuses_what_is_not_a_terrain():
    with pytest.raises(TerrainError, match="segments: is missing"):
        Terrain.from_dict({"name": "x"})
    with pytest.raises(TerrainError, match=r"unknown field\(s\) \['heights'\]"):
        Terrain.from_dict({"segments": [[0, 1, 0]], "heights": []})
    with pytest.raises(TerrainError, match="must be an object"):
        Terrain.from_dict([[0, 1, 0]])


def test_touching_segments_are_allowed_sorted_and_round_trip():
    t = Terrain.from_dict({"segments": [[2, 3, 0.2], [0, 1, 0.0], [1, 2, 0.1]], "name": "steps"})
    assert t.segments == ((0.0, 1.0, 0.0), (1.0, 2.0, 0.1), (2.0, 3.0, 0.2))
    assert Terrain.from_dict(t.as_dict()) == t
    assert t.gaps() == []


def test_height_segment_and_gaps():
    t = Terrain.from_segments([[0, 1, 0.0], [1, 2, 0.3], [2, 2.5, 0.1], [3, 4, -0.2]])
    xs = np.array([-0.5, 0.0, 0.5, 1.0, 1.5, 2.0, 2.25, 2.5, 2.75, 3.0, 4.0, 4.5])
    # closed intervals; at a shared end the higher segment (1.0 -> 0.3, 2.0 -> 0.3)
    expect_i = [-1, 0, 0, 1, 1, 1, 2, 2, -1, 3, 3, -1]
    np.testing.assert_array_equal(t.segment_index(xs), expect_i)
    expect_h = [np.nan, 0, 0, 0.3, 0.3, 0.3, 0.1, 0.1, np.nan, -0.2, -0.2, np.nan]
    np.testing.assert_array_equal(t.height_at(xs), expect_h)
    assert t.height_at(1.0) == 0.3 and math.isnan(t.height_at(2.75)) and t.segment_index(3.5) == 3
    assert t.is_ground(0.5) and not t.is_ground(2.75)
    assert t.gaps() == [(2.5, 3.0)]
    assert t.x_range == (0.0, 4.0)


def test_flat_is_one_segment_at_zero_everywhere():
    t = flat()
    assert t.segments == ((-FLAT_HALF_WIDTH, FLAT_HALF_WIDTH, 0.0),)
    assert t == PRESETS["flat"] == generate("flat")
    assert t.height_at(1e5) == 0.0 and t.gaps() == []


def _diffs(t):
    a = t.array
    return a[1:-1, 0], a[1:-1, 1], np.diff(a[:, 2])


@pytest.mark.parametrize("direction", ["up", "down", "updown"])
@pytest.mark.parametrize("step_height,tread", [(0.05, 0.4), (0.2, 0.7)])
def test_stairs_rise_and_tread_as_asked(direction, step_height, tread):
    t = stairs(step_height=step_height, tread=tread, direction=direction, seed=4, length=20.0)
    a = t.array
    # a run-up at 0 from RUN_UP_START to 2 m, treads to at least 20 m, a run-out of RUN_OUT
    assert a[0].tolist() == [RUN_UP_START, 2.0, 0.0]
    treads = a[1:-1]
    np.testing.assert_allclose(treads[:, 1] - treads[:, 0], tread, rtol=1e-12)
    assert treads[-1, 1] >= 20.0 > treads[-1, 0]
    rises = np.diff(a[:-1, 2])
    np.testing.assert_allclose(np.abs(rises), step_height, rtol=1e-9)
    assert a[-1, 1] - a[-1, 0] == pytest.approx(RUN_OUT) and a[-1, 2] == a[-2, 2]
    assert t.gaps() == []
    if direction == "up":
        assert (rises > 0).all()
    elif direction == "down":
        assert (rises < 0).all()
    else:
        assert (rises > 0).any() and (rises < 0).any() and rises[0] > 0


def test_stones_gap_and_stone_as_asked():
    t = stepping_stones(stone=0.5, gap=0.3, seed=2)
    gaps = np.array(t.gaps())
    np.testing.assert_allclose(gaps[:, 1] - gaps[:, 0], 0.3, rtol=1e-9)
    stones = t.array[2:-1]  # after the run-up and the flat ground before the first gap
    np.testing.assert_allclose(stones[:, 1] - stones[:, 0], 0.5, rtol=1e-9)
    assert (t.heights == 0.0).all()
    assert len(gaps) >= int(18 / 0.8)


def test_rough_heights_have_the_asked_sigma():
    t = rough(segment=0.1, sigma=0.05, seed=9)
    body = t.array[1:-1]
    np.testing.assert_allclose(body[:, 1] - body[:, 0], 0.1, rtol=1e-9)
    assert len(body) == 180
    assert body[:, 2].std() == pytest.approx(0.05, rel=0.15)  # 180 draws: the std's own error is 5 %
    assert t.gaps() == []


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_generator_is_seeded(kind):
    a, b, c = generate(kind, seed=11), generate(kind, seed=11), generate(kind, seed=12)
    assert a == b
    assert a != c
    assert a.x_range[0] == RUN_UP_START and a.x_range[1] >= 20.0 + RUN_OUT
    assert a.height_at(0.0) == 0.0  # the start's ground is the datum


def test_mix_has_every_kind_somewhere():
    t = mix(seed=1, length=60.0)
    rises = np.abs(np.diff(t.heights))
    assert t.gaps()  # stones
    assert np.isclose(rises, 0.1).any()  # stairs
    assert ((rises > 0) & ~np.isclose(rises, 0.1)).any()  # rough ground


@pytest.mark.parametrize("kind,options,field,words", [
    ("stairs", {"step_height": -0.1}, "options.step_height", "must lie in (0, 0.5]"),
    ("stairs", {"step_height": 1e9}, "options.step_height", "must lie in (0, 0.5]"),
    ("stairs", {"step_height": True}, "options.step_height", "must be a number, got True"),  # not 1 m
    ("stairs", {"step_height": "0.1"}, "options.step_height", "must be a number, got '0.1'"),
    ("stairs", {"direction": "sideways"}, "options.direction", "'up', 'down', 'updown'"),
    ("stairs", {"max_flight": 0}, "options.max_flight", "[1, 20]"),
    ("stairs", {"max_flight": 2.5}, "options.max_flight", "whole number"),
    ("stones", {"gap": 0.0}, "options.gap", "[0.05, 3]"),
    ("stones", {"stone": "big"}, "options.stone", "must be a number"),
    ("rough", {"sigma": math.nan}, "options.sigma", "finite"),
    ("rough", {"length": 1.0}, "options.length", "beyond run_up = 2"),
    ("rough", {"length": 1e9}, "options.length", "(-2, 1000]"),
    ("rough", {"segment": 1e-9}, "options.segment", "[0.05, 10]"),
    ("rough", {"colour": 1}, "options.colour", "its options: segment, sigma, length, run_up"),
    ("stairs", {"bogus": 1}, "options.bogus", "its options: step_height, tread, direction, max_flight, length"),
    ("flat", {"length": 5}, "options.length", "flat takes no option 'length'; it takes none"),
    ("spiral", {}, "kind", "'flat', 'stairs'"),
])
def test_generator_options_are_checked(kind, options, field, words):
    with pytest.raises(TerrainError) as e:
        generate(kind, **options)
    assert e.value.field == field and words in e.value.message, e.value


@pytest.mark.parametrize("kind,options", [
    ("stairs", {"tread": 0.1, "length": 500}),  # 4,982 segments: counted, not built
    ("rough", {"segment": 0.05, "length": 300.0}),
    ("stones", {"stone": 0.05, "gap": 0.05, "length": 500.0}),
    ("mix", {"length": 1000.0}),
])
def test_a_course_of_too_many_segments_is_refused_before_it_is_built(kind, options, monkeypatch):
    import workers.model.terrain_courses as tc

    def never(*a, **k):
        raise AssertionError("built")

    for f in ("_stairs_features", "_rough_features", "_stones_features"):
        monkeypatch.setattr(tc, f, never)
    with pytest.raises(TerrainError) as e:
        generate(kind, **options)
    assert e.value.field == "options" and f"more than MAX_SEGMENTS = {MAX_SEGMENTS}" in e.value.message


def test_a_climb_beyond_the_height_bound_is_refused_naming_the_options():
    with pytest.raises(TerrainError) as e:
        stairs(direction="up", step_height=0.5, tread=0.05, length=105.0)  # 2,060 rises of 0.5 m
    assert e.value.field == "options" and "beyond ±1000 m" in e.value.message


@pytest.mark.parametrize("seed", range(12))
def test_the_segment_count_known_before_building_is_the_courses_or_more(seed):
    """Exact for stairs and rough; at least the built count for stones (the phase is the seed's) and mix."""
    from workers.model.course_options import feature_count

    rng = np.random.default_rng(seed)
    pitch = lambda: float(rng.uniform(0.05, 3.0))  # noqa: E731
    span = dict(length=float(rng.uniform(3.0, 60.0)), run_up=2.0)
    cases = [("stairs", dict(step_height=0.1, tread=pitch(), direction="updown", max_flight=5, **span), True),
             ("rough", dict(segment=pitch(), sigma=0.05, **span), True),
             ("stones", dict(stone=pitch(), gap=pitch(), height_sigma=0.0, **span), False),
             ("mix", dict(chunk=float(rng.uniform(0.5, 8.0)), step_height=0.1, tread=pitch(), stone=pitch(),
                          gap=pitch(), segment=pitch(), sigma=0.05, **span), False)]
    for kind, o, exact in cases:
        built = len(generate(kind, seed=seed, **o)) - 2  # less the run-up and the run-out
        counted = feature_count(kind, o)
        assert counted == built if exact else counted >= built, (kind, o, counted, built)


def _numbers():
    from workers.model.course_options import OPTIONS, Number

    return [(kind, name, t) for kind, table in OPTIONS.items() for name, t in table.items() if isinstance(t, Number)]


@pytest.mark.parametrize("kind,name,bound", _numbers(), ids=[f"{k}-{n}" for k, n, _ in _numbers()])
def test_every_numeric_option_is_bounded_by_what_a_one_metre_leg_meets(kind, name, bound):
    # trial defect (issue 32): stairs of 10 m rises were accepted (and 100 m gaps, 1 mm treads, 1,000-step flights)
    assert bound.why and bound.high <= {"length": 1000, "run_up": 100, "max_flight": 20}.get(name, 50)
    for value in (bound.high * 2 + 1, bound.low - 1 if bound.low > 0 or not bound.low_open else bound.low):
        with pytest.raises(TerrainError) as e:
            generate(kind, **{name: int(value) if bound.whole else value})
        assert e.value.field == f"options.{name}", e.value
        assert f"must lie in {bound.interval} ({bound.unit}), got " in e.value.message and bound.why in e.value.message
    # the bound itself is taken (a kilometre of mix in its coarser pieces: its defaults' would pass MAX_SEGMENTS)
    coarse = {"segment": 1.0} if (kind, name) == ("mix", "length") else {}
    assert generate(kind, **{name: bound.high if name != "run_up" else 15.0}, **coarse)
