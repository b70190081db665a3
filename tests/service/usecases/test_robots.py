"""The robots use cases (service/usecases/robots.py), against SQLite and Postgres: add (fields, a preset, a scaled
image), list, show with usage; the errors each front door answers the same way."""

import math

import pytest
from pydantic import ValidationError

from db.records import JobKind
from service.usecases import robots
from service.usecases.errors import Conflict, InvalidRequest, NotFound


def add(ctx, **fields):
    return robots.add_robot(ctx, robots.RobotRequest(**fields))


def test_the_paper_robot_is_stored_by_the_migration_with_the_papers_numbers(ctx):
    (paper,) = robots.list_robots(ctx)
    # the paper's hopper (../shared/reference/README.md): 80 kg, g = 10, a 1 m leg, 32 kN/m
    assert (paper.id, paper.name) == (1, "paper")
    assert paper.params == {"m": 80.0, "g": 10.0, "l0": 1.0, "k": 32000.0, "eps": 0.01, "t_max": 2.0}
    assert paper.theta == [-0.5, 1.0] and (paper.p_c_max, paper.p_r_max) == (10000.0, 10000.0)
    assert (paper.s1, paper.s2, paper.xdot_range, paper.y_range) == (1.0, 0.3, [0.0, 7.0], [1.0, 2.0])
    assert paper.force_unit == 1000.0 and paper.time_unit == math.sqrt(0.1)


def test_the_small_preset_is_added_by_name_with_its_scaled_numbers(ctx):
    small = add(ctx, preset="small")
    # lam = 0.5, mu = 0.125 by hand: m 80 * 0.125, l0 1 * 0.5, k 32000 * 0.125 / 0.5, forces * 0.125,
    # speeds * sqrt(0.5), heights * 0.5
    assert small.name == "small" and small.id != 1
    assert (small.params["m"], small.params["l0"], small.params["k"]) == (10.0, 0.5, 8000.0)
    assert small.p_c_max == pytest.approx(1250.0) and small.s2 == pytest.approx(0.15)
    assert small.s1 == pytest.approx(math.sqrt(0.5)) and small.xdot_range[1] == pytest.approx(7 * math.sqrt(0.5))
    assert small.y_range == pytest.approx([0.5, 1.0])
    shown = robots.show_robot(ctx, "small")
    assert shown.usage == {} and shown.params == small.params
    assert [r.name for r in robots.list_robots(ctx)] == ["paper", "small"]


def test_a_scaled_image_of_a_stored_robot_is_the_similar_robot(ctx):
    half = add(ctx, scale_from="paper", lam=0.5, mu=0.125, name="half")
    small = robots.robot_of({**robots.show_robot(ctx, "half").model_dump(include={"params", "theta", "p_c_max",
                                                                                  "p_r_max", "s1", "s2", "xdot_range",
                                                                                  "y_range"}), "name": "small"})
    from workers.model.robot import SMALL

    assert small == SMALL and half.description  # the numbers of the preset derived the same way
    with pytest.raises(InvalidRequest, match="^lam: a scaled robot needs|^mu: a scaled robot needs"):
        add(ctx, scale_from="paper", lam=0.5, name="nomu")
    with pytest.raises(NotFound, match="no robot named 'nobody'"):
        add(ctx, scale_from="nobody", lam=0.5, mu=0.1, name="x")


def test_a_robot_from_its_fields_absent_ones_the_papers(ctx):
    r = add(ctx, name="heavy", params={"m": 120.0, "k": 48000.0}, p_c_max=15000.0, p_r_max=15000.0,
            description="a heavier hopper")
    assert r.params == {"m": 120.0, "g": 10.0, "l0": 1.0, "k": 48000.0, "eps": 0.01, "t_max": 2.0}
    assert r.force_unit == pytest.approx(1.25 * 120 * 10) and r.description == "a heavier hopper"
    assert robots.require_robot(ctx, "heavy")[1].params.m == 120.0


@pytest.mark.parametrize("fields, field", [
    ({"name": "low", "y_range": (0.5, 2.0)}, "y_range"),  # below the leg length (1 m)
    ({"name": "rev", "theta": (0.8, -0.2)}, "theta"),
    ({"name": "wide", "theta": (-1.6, 1.0)}, "theta"),
    ({"name": "box", "xdot_range": (3.0, 3.0)}, "xdot_range"),
    ({"name": "leg", "params": {"l0": 2.5}}, "y_range"),  # a 2.5 m leg with the paper's box: its floor is 1 m
    ({"params": {"m": 50.0}}, "name"),
])
def test_a_bad_robot_is_refused_naming_its_field_and_nothing_is_stored(ctx, fields, field):
    with pytest.raises(InvalidRequest) as exc:
        add(ctx, **fields)
    assert str(exc.value).startswith(f"{field}: ")
    assert [r.name for r in robots.list_robots(ctx)] == ["paper"]


@pytest.mark.parametrize("fields, where", [
    ({"name": "neg", "params": {"m": -80.0}}, ("params", "m")),
    ({"name": "zero", "s1": 0.0}, ("s1",)),
    ({"name": "Bad Name"}, ("name",)),
    ({"name": "inf", "p_c_max": math.inf}, ("p_c_max",)),
])
def test_a_non_physical_number_is_refused_by_the_request_model(fields, where):
    with pytest.raises(ValidationError) as exc:
        robots.RobotRequest(**fields)
    assert exc.value.errors()[0]["loc"] == where


def test_a_taken_name_is_a_conflict_and_a_presets_name_keeps_its_numbers(ctx):
    add(ctx, preset="small")
    with pytest.raises(Conflict, match="exists already"):
        add(ctx, preset="small")
    with pytest.raises(Conflict, match="exists already"):
        add(ctx, name="paper", params={"m": 90.0})
    add(ctx, name="mine")
    with pytest.raises(Conflict, match="exists already"):
        add(ctx, name="mine", params={"m": 90.0})
    with pytest.raises(InvalidRequest, match="^preset: give a preset alone"):
        add(ctx, preset="small", p_c_max=10.0)
    assert [r.name for r in robots.list_robots(ctx)] == ["paper", "small", "mine"]


def test_a_presets_name_with_other_numbers_is_refused(ctx):
    with pytest.raises(Conflict, match="'small' is a preset's name"):
        add(ctx, name="small", params={"m": 12.0})
    assert robots.robot_id_of(ctx, None) is None
    with pytest.raises(NotFound, match="no robot named 'small'.*one of the presets"):
        robots.require_robot(ctx, "small")


def test_usage_counts_the_rows_that_belong_to_a_robot(ctx):
    small = add(ctx, preset="small")
    ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, robot_id=small.id)
    assert robots.show_robot(ctx, "small").usage == {"jobs": 1}
    assert robots.show_robot(ctx, "paper").usage == {}
    with pytest.raises(NotFound, match="no robot named 'ghost'"):
        robots.show_robot(ctx, "ghost")
