"""A stored plan made on a terrain executed through the use case (issue 32), on SQLite and Postgres: on the plan's
terrain (its footholds on that ground, re-simulated), the execution row naming it; a terrain-blind controller's
trip ends a trial with the descent's reason; the terrain laws refused for a flat plan; the plan's figure drawn
over the terrain."""

import struct

import pytest

from service.planning.terrain_execution import TerrainTrial
from service.usecases import executions, plans
from service.usecases.errors import InvalidRequest
from workers.model import make_propagator, terrain_courses
from workers.model.robot import PAPER
from workers.model.terrain_step import TerrainPropagator

GOAL = (3.0, 1.3)
STAIRS = terrain_courses.PRESETS["stairs"]


@pytest.fixture
def stairs_plan(ctx, trained):
    out = plans.make_plan(ctx, plans.plan_request(start=(0.0, 2.0, 1.3), goal=GOAL, terrain="stairs", goal_x=5.0,
                                                  seed=1))
    assert out.found and out.terrain_id is not None
    return out


def _run(ctx, plan_id, **fields):
    return executions.execute_plan(ctx, plan_id, executions.ExecutionRequest(plant="fast", trials=3, **fields))


def test_a_terrain_plan_runs_on_its_terrain_and_the_execution_names_it(ctx, stairs_plan):
    ex = _run(ctx, stairs_plan.id, controller="online-foothold")
    assert ex.terrain_id == stairs_plan.terrain_id == ctx.store.executions.get(ex.id).terrain_id
    assert ex.summary.success_rate == 1.0 and ex.summary.failures == {}
    fast = TerrainPropagator(make_propagator("fast", PAPER.params, dt=PAPER.dt), STAIRS)
    for t in ex.trials:
        assert isinstance(t, TerrainTrial) and t.start_x == 0.0 and t.goal_x == 5.0 and t.end_x >= 5.0
        assert t.records[0].apex == (0.0, 2.0, 1.3)
        for r in t.records:  # each step where the stairs' own step puts it: on their ground, at their height
            out = fast.propagate(r.apex, r.control)
            assert out.ok and r.foothold == pytest.approx(out.foothold, abs=1e-12)
            assert STAIRS.is_ground(r.foothold[0]) and STAIRS.height_at(r.foothold[0]) == r.foothold[1]
            assert r.next_apex == pytest.approx(out.next_state, abs=1e-12)
    back = executions.get_execution(ctx, ex.id)  # read back from the store: the terrain's fields kept
    assert all(isinstance(t, TerrainTrial) for t in back.trials) and back.trials == ex.trials
    assert back.model_dump(mode="json")["trials"][0]["records"][0]["foothold"] == list(ex.trials[0].records[0].foothold)


def test_a_blind_controller_trips_on_the_stairs_with_the_reason(ctx, stairs_plan):
    # the policy sees (xdot, Y - h of its last foothold) only; pushed, its touchdowns meet the risers
    ex = _run(ctx, stairs_plan.id, controller="policy-blind", push_sigma=0.3)
    assert ex.summary.success_rate == 0.0 and ex.summary.failures == {"tripped": 3}
    fast = TerrainPropagator(make_propagator("fast", PAPER.params, dt=PAPER.dt), STAIRS)
    for t in ex.trials:
        last = t.records[-1]
        assert not t.success and t.failure == "tripped" and t.reason.startswith(f"step {t.steps} failed: tripped")
        assert last.foothold is None and last.next_state is None
        assert fast.propagate(last.apex, last.control).kind == "tripped"  # the stairs' own step trips there too


def test_the_terrain_laws_are_for_terrain_plans(ctx, trained):
    flat = plans.make_plan(ctx, plans.plan_request(start=(2.0, 1.3), goal=GOAL, seed=1))
    for name in ("online-foothold", "nmpc"):
        with pytest.raises(InvalidRequest, match=f"controller: '{name}' sees the terrain"):
            _run(ctx, flat.id, controller=name)
    assert ctx.store.executions.count() == 0
    ex = _run(ctx, flat.id, controller="open-loop")  # a flat plan's execution is as before: flat trials
    assert ex.terrain_id is None and type(ex.trials[0]).__name__ == "Trial"


def _png_size(png: bytes) -> tuple[int, int]:
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and png[12:16] == b"IHDR"
    return struct.unpack(">II", png[16:24])


def test_the_figure_of_a_terrain_plan_is_drawn_over_its_terrain(ctx, stairs_plan):
    png = plans.plan_figure(ctx, stairs_plan.id)
    flat = plans.make_plan(ctx, plans.plan_request(start=(2.0, 1.3), goal=GOAL, seed=1))
    flat_png = plans.plan_figure(ctx, flat.id)
    w, h = _png_size(png)
    assert (w, h) == (13 * 110, int(4.8 * 110)) and _png_size(flat_png) == (12 * 110, int(4.8 * 110))
    assert png != flat_png


def test_a_terrain_executions_figure_draws_its_trials_over_the_terrain(ctx, stairs_plan):
    blind = _run(ctx, stairs_plan.id, controller="policy", push_sigma=0.3)
    aware = _run(ctx, stairs_plan.id, controller="online-foothold")
    a, b = executions.execution_figure(ctx, blind.id), executions.execution_figure(ctx, aware.id)
    assert _png_size(a) == _png_size(b) == (15 * 100, int(4.8 * 100)) and a != b
    gifs = [executions.execution_animation(ctx, e.id, 0) for e in (blind, aware)]  # over the terrain (a 409 once)
    assert all(g[:6] == b"GIF89a" for g in gifs) and gifs[0] != gifs[1]


def test_the_nmpcs_time_per_decision_is_the_requests_and_stored_with_it(ctx, stairs_plan):
    from pydantic import ValidationError

    ex = executions.execute_plan(ctx, stairs_plan.id, executions.ExecutionRequest(
        plant="fast", trials=1, controller="nmpc", controller_options={"budget_ms": 30.0}))
    solved = [r for r in ex.trials[0].records if r.law_mode == "solved"]
    # it weighs pairs until its budget is spent: every solved decision took at least that long (default 2 ms)
    assert solved and min(r.solve_ms for r in solved) >= 30.0
    assert ctx.store.executions.get(ex.id).parameters["controller_options"] == {"budget_ms": 30.0}
    before = ctx.store.executions.count()
    for bad in (0.1, 1000.0, True, "5"):
        with pytest.raises(ValidationError, match="budget_ms"):
            executions.ExecutionRequest(controller="nmpc", controller_options={"budget_ms": bad})
    with pytest.raises(InvalidRequest, match="controller_options.budget_ms: the time per decision of nmpc only"):
        _run(ctx, stairs_plan.id, controller="online-foothold", controller_options={"budget_ms": 5.0})
    assert ctx.store.executions.count() == before
