"""Plans on a terrain through the use case (issue 32), against SQLite and Postgres: the terrain named, stored with
the plan and read back with it; flat ground without a goal position is the flat plan; every mistake a 422 that
names it, with nothing stored."""

import pytest
from pydantic import ValidationError

from service.usecases import plans, terrains
from service.usecases.errors import Conflict, InvalidRequest, NotFound
from service.usecases.terrain_plans import TerrainPlanOutcome
from workers.model import terrain_courses

GOAL = (3.0, 1.3)


def test_a_plan_on_a_preset_is_stored_with_it_and_read_back(ctx, trained):
    req = plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain="stairs", goal_x=5.0, seed=1, verify=True)
    out = plans.make_plan(ctx, req)
    assert isinstance(out, TerrainPlanOutcome) and out.found and out.verification.verified, out.verification
    stairs = ctx.store.terrains.get("stairs")  # stored on its first use, under its name
    assert stairs.segments == [list(s) for s in terrain_courses.PRESETS["stairs"].segments]
    assert out.terrain == "stairs"
    up = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain="stairs-up", goal_x=5.0))
    assert up.terrain == "stairs-up" == ctx.store.terrains.get_id(up.terrain_id).name  # not its kind's "stairs"
    assert out.terrain_id == stairs.id == ctx.store.plans.get(out.id).terrain_id
    assert out.steps[-1].next_state[0] >= 5.0 and all(len(s.foothold) == 2 for s in out.steps)
    back = plans.get_plan(ctx, out.id)
    assert isinstance(back, TerrainPlanOutcome) and back.steps == out.steps and back.terrain_id == stairs.id
    again = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain=stairs.id, goal_x=5.0,
                                                    seed=1))
    assert again.steps == out.steps and ctx.store.terrains.count() == 3  # flat, stairs, stairs-up: each stored once
    assert terrains.show_terrain(ctx, stairs.id).usage == {"plans": 2}
    assert plans.plan_figure(ctx, out.id)[:4] == b"\x89PNG"  # drawn over the terrain (test_terrain_executions.py)


def test_an_inline_terrain_is_stored_once_and_flat_is_the_flat_plan(ctx, trained):
    segs = [[-2.0, 2.0, 0.0], [2.0, 30.0, 0.05]]
    a = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain={"segments": segs}, goal_x=4.0))
    b = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain={"segments": segs}, goal_x=4.0))
    assert a.found and a.terrain_id == b.terrain_id and ctx.store.terrains.get_id(a.terrain_id).name is None
    assert a.terrain is None and plans.get_plan(ctx, a.id).terrain is None  # unnamed, as its row says (not "")
    # trial defect (issue 32): segments sent inline (`hopper plan --terrain FILE`) that a named terrain holds were
    # planned on that row (terrain_id) with "terrain" null
    ramp = terrains.add_terrain(ctx, terrains.TerrainRequest(name="ramp", segments=[[-2.0, 2.0, 0.0], [2.0, 30.0, 0.1]]))
    c = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain={"segments": [
        [-2.0, 2.0, 0.0], [2.0, 30.0, 0.1]]}, goal_x=4.0, max_nodes=1))
    assert c.terrain_id == ramp.id and c.terrain == "ramp" == plans.get_plan(ctx, c.id).terrain
    flat = plans.make_plan(ctx, plans.plan_request(start=(2.0, 1.3), goal=(5.0, 1.3), seed=2))
    on_flat = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=(5.0, 1.3), seed=2, terrain="flat"))
    assert flat.found and on_flat.terrain_id == 1 and ctx.store.plans.get(flat.id).terrain_id is None
    assert on_flat.terrain == "flat"
    # flat's usage counts what ?terrain=flat lists: the plan made on it and the one made without a terrain
    assert terrains.show_terrain(ctx, "flat").usage == {"plans": 2} == {"plans": plans.list_plans(
        ctx, plans.PlansQuery(terrain="flat")).total}
    assert [(s.control, s.next_state) for s in flat.steps] == [(s.control, s.next_relative) for s in on_flat.steps]


@pytest.mark.parametrize("terrain,message", [
    ({"segments": [[0, 2, 0], [1, 3, 0.1]]}, r"segments\[1\]: overlaps segments\[0\]"),
    ({"segments": [[0, 2, 0], [5, 3, 0.1]]}, r"segments\[1\]: is reversed"),
    ({"segments": [[0, 0, 0]]}, r"segments\[0\]: is empty"),
    ({"segments": []}, "segments: is empty"),
    ({"segments": [[0, 2, float("nan")]]}, r"segments\[0\]: height is not finite"),
    ({"segments": [[i, i + 1, 0] for i in range(4097)]}, "more than MAX_SEGMENTS = 4096"),
])
def test_bad_segments_are_refused_naming_them(terrain, message):
    with pytest.raises(ValidationError, match=message):
        plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain=terrain)


@pytest.mark.parametrize("fields,error,message", [
    ({"start": (2.7, 2.0, 1.3), "terrain": "stones"}, InvalidRequest, "lies over a gap"),
    ({"start": (0.0, 2.0, 0.95), "terrain": "stairs"}, InvalidRequest, "not above the leg length l0 = 1 m"),
    ({"start": (0.0, 2.0, 2.5), "terrain": "stairs"}, InvalidRequest, "relative to the ground under it"),
    ({"start": (3.0, 2.0, 1.3), "terrain": "flat", "goal_x": 1.0}, InvalidRequest, "goal_x: 1 m lies behind"),
    ({"start": (0.0, 2.0, 1.3), "terrain": 999}, NotFound, "no terrain with id 999"),
    ({"start": (0.0, 2.0, 1.3), "terrain": "moon"}, NotFound, "no terrain named 'moon'"),
])
def test_bad_starts_and_terrains_store_nothing(ctx, fields, error, message):
    # refused for what the request holds, before a policy is looked up (there is none here)
    stones = terrain_courses.PRESETS["stones"]
    assert stones.is_ground(0.0) and not stones.is_ground(2.7)  # the case's premise
    with pytest.raises(error, match=message):
        plans.make_plan(ctx, plans.plan_request(goal=GOAL, **fields))
    assert ctx.store.plans.count() == 0 and [t.name for t in ctx.store.terrains.list()] == ["flat"]


@pytest.mark.parametrize("fields,message", [
    ({"start": (0.0, 2.0, 1.3)}, r"start: \[X, xdot, Y\] is a start on a terrain"),
    ({"start": (2.0, 1.3), "terrain": "flat"}, r"on a terrain the start is \[X, xdot, Y\]"),
    ({"start": (2.0, 1.3), "goal_x": 3.0}, "goal_x: a goal position needs a terrain"),
])
def test_the_start_fits_the_terrain(fields, message):
    with pytest.raises(ValidationError, match=message):
        plans.plan_request(goal=GOAL, **fields)


def test_terrains_added_listed_and_shown(ctx):
    gen = terrains.add_terrain(ctx, terrains.TerrainRequest(name="my-stones", generate={
        "kind": "stones", "seed": 3, "options": {"gap": 0.2}}))
    assert gen.kind == "stones" and gen.options == {"seed": 3, "gap": 0.2} and gen.gaps > 0
    assert gen.segments == [list(s) for s in terrain_courses.generate("stones", seed=3, gap=0.2).segments]
    plain = terrains.add_terrain(ctx, terrains.TerrainRequest(segments=[[0, 1, 0], [1, 2, 0.1]]))
    assert plain.name is None and plain.height_range == [0.0, 0.1]
    with pytest.raises(Conflict, match="exists already"):
        terrains.add_terrain(ctx, terrains.TerrainRequest(name="my-stones", segments=[[0, 1, 0]]))
    with pytest.raises(InvalidRequest, match="^name: 'stairs' is a preset's name"):  # bad input, as the pattern
        terrains.add_terrain(ctx, terrains.TerrainRequest(name="stairs", segments=[[0, 1, 0]]))
    with pytest.raises(InvalidRequest, match=r"terrain.segments\[1\]: overlaps"):
        terrains.add_terrain(ctx, terrains.TerrainRequest(segments=[[0, 2, 0], [1, 3, 0]]))
    with pytest.raises(InvalidRequest, match="generate.kind: must be one of"):
        terrains.add_terrain(ctx, terrains.TerrainRequest(generate={"kind": "lava"}))
    page = terrains.list_terrains(ctx)
    assert page.total == 3 and [t.name for t in page.items] == ["flat", "my-stones", None]
    assert page.items[1].segments is None and terrains.show_terrain(ctx, gen.id).usage == {}
    # a stored terrain's name is a terrain reference too
    assert plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain="my-stones").terrain == "my-stones"
