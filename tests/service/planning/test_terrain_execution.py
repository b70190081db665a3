"""Executions on a terrain plant: on flat ground the flat executor's trials number for number; a trip or a miss ends
a trial with the descent's reason; success is the goal gait beyond the goal position."""


import pytest

from service.planning.controllers import make_controller, make_terrain_controller
from service.planning.execution import Executor, Plant
from service.planning.result import PlanResult, PlanStep
from service.planning.terrain_verify import verify_terrain_plan
from workers.control_laws import make_law
from workers.model import terrain_courses as tc
from workers.model.terrain import Terrain, flat
from workers.model.terrain_step import make_terrain_propagator

START, GOAL = (2.0, 1.3), (3.0, 1.3)


@pytest.fixture(scope="module")
def plan():
    """Two steps towards (2.5, 1.3) then (3, 1.3), each the online law's control on the fast model."""
    from workers.model import make_propagator

    law, fast, x, steps = make_law("online", None), make_propagator("fast"), START, []
    for fp in ((2.5, 1.3), GOAL):
        u = law.control(x, fp)
        nxt = fast.propagate(x, u).next_state
        steps.append(PlanStep(state=x, fixed_point=fp, control=u, next_state=nxt, v_next=law.lyapunov.at(nxt, fp),
                              v_goal=law.lyapunov.at(nxt, GOAL)))
        x = nxt
    return PlanResult(found=True, status="found", message="", n_steps=2, tree_size=3, policy_id=None, planner="test",
                      elapsed_ms=0.0, steps=steps)


def _empty():
    return PlanResult(found=True, status="found", message="", n_steps=0, tree_size=1, policy_id=None, planner="none",
                      elapsed_ms=0.0, steps=[])


COMPARED = ("success", "success_after_hold", "reason", "steps", "v_goal", "v_goal_after_hold", "largest_v", "end_state")
STEP_FIELDS = ("phase", "state", "push", "fixed_point", "control", "next_state", "v_before", "v_next", "v_goal",
               "decay_met", "fallback", "online_target")


@pytest.mark.parametrize("controller,plant,sigma", [("open-loop", "fast", 0.3), ("online", "fast", 0.3),
                                                    ("open-loop", "reference", 0.0), ("policy-free online", "fast", 2.0)])
def test_on_flat_ground_an_execution_is_the_flat_executors(plan, controller, plant, sigma):
    name = "online" if controller.startswith("policy-free") else controller
    flat_ex = Executor(make_controller(name, None, GOAL), plan, START, GOAL, plant=Plant(plant), push_sigma=sigma)
    on_flat = Executor(make_terrain_controller(name, None, GOAL, flat()), plan, (-1.5, *START), GOAL,
                       plant=Plant(plant, terrain=flat()), push_sigma=sigma)
    a, ta = flat_ex.run(4, seed=3)
    b, tb = on_flat.run(4, seed=3)
    assert a.success_rate == b.success_rate and a.failures == b.failures
    for x, y in zip(ta, tb):
        assert [getattr(x, f) for f in COMPARED] == [getattr(y, f) for f in COMPARED]
        assert len(x.records) == len(y.records)
        for r, s in zip(x.records, y.records):
            assert [getattr(r, f) for f in STEP_FIELDS] == [getattr(s, f) for f in STEP_FIELDS]
            assert s.apex[0] >= -1.5 and s.apex[1:] == (r.state[0], r.state[1])  # X forward, Y the flat y on 0
    if sigma == 2.0:  # pushes out of the valid states end both alike, the trial's failure the summary's key
        assert any(t.reason.startswith("pushed") for t in tb)
        assert all(t.failure == "pushed out of the valid states" for t in tb if t.reason.startswith("pushed"))
        assert b.failures == {"pushed out of the valid states": sum(t.reason.startswith("pushed") for t in tb)}


def _toe_lands_at(u, state=(0.0, *START)):
    return make_terrain_propagator(flat(), "fast").propagate(state, u).foothold[0]


def test_a_trip_a_miss_or_the_courses_end_ends_a_trial_with_the_descents_reason(plan):
    u = plan.steps[0].control
    x_f = _toe_lands_at(u)
    riser = Terrain(((-2.0, x_f - 0.05, 0.0), (x_f - 0.05, 30.0, 0.15)))  # its toe is ~6 cm up 5 cm before x_f
    hole = Terrain(((-2.0, x_f - 0.3, 0.0), (x_f + 0.3, 30.0, 0.0)))
    ends = Terrain(((-2.0, x_f - 0.3, 0.0),))  # the course ends 30 cm before the toe comes down
    for terrain, kind in ((riser, "tripped"), (hole, "missed"), (ends, "off the end")):
        ex = Executor(make_terrain_controller("open-loop", None, GOAL, terrain), plan, (0.0, *START), GOAL,
                      plant=Plant("fast", terrain=terrain))
        summary, trials = ex.run(2, seed=0)
        assert summary.success_rate == 0.0 and summary.failures == {kind: 2}
        t = trials[0]
        assert t.failure == kind and t.steps == 1 and t.reason == f"step 1 failed: {kind}: " + t.reason.split(": ", 2)[2]
        assert t.records[0].foothold is None and t.records[0].next_state is None and t.end_x == 0.0
        # a plan's re-simulation says it once, as the trial does (it read "failed: tripped: tripped: the toe ...")
        why = verify_terrain_plan(plan, (0.0, *START), GOAL, terrain, propagator=make_terrain_propagator(terrain,
                                                                                                         "fast")).reason
        assert why == f"step from [0.0, 2.0, 1.3] failed: {t.reason.split(': ', 1)[1]}", why


def test_success_is_the_goal_gait_beyond_the_goal_position_on_a_course():
    terrain = tc.stairs(step_height=0.1, seed=2)
    ex = Executor(make_terrain_controller("online-foothold", None, GOAL, terrain), _empty(), (0.0, *START), GOAL,
                  plant=Plant("fast", terrain=terrain), goal_x=9.0)
    summary, trials = ex.run(2, seed=0)
    assert summary.success_rate == 1.0
    law = ex.controller.law
    for t in trials:
        last = t.records[-1]
        assert last.next_apex[0] >= 9.0 and last.v_goal <= 0.1 and t.end_x == last.next_apex[0]
        assert all(r.phase == "hold" and r.fixed_point == GOAL for r in t.records)
        # every foothold on ground, the margin from its segment's ends where the height changes
        for r in t.records:
            seg = terrain.segment_index(r.foothold[0])
            assert seg >= 0 and terrain.heights[seg] == r.foothold[1]
            assert law.footholds.admissible(r.apex, r.control[0]) == seg
        # the relative state is the apex minus the last foothold's height
        for r0, r1 in zip(t.records, t.records[1:]):
            assert r1.state == pytest.approx((r1.apex[1], r1.apex[2] - r0.foothold[1]), abs=1e-12)
        assert t.energy == pytest.approx(sum(r.energy for r in t.records)) and t.energy > 0
    # the same course with the goal beyond what the steps allow: the step limit, with its reason
    from service.planning import terrain_execution

    old, terrain_execution.MAX_STEPS = terrain_execution.MAX_STEPS, 3
    try:
        t = ex.trial(0, 0)
    finally:
        terrain_execution.MAX_STEPS = old
    assert not t.success and t.failure == "step limit" and t.steps == 3


def test_a_start_over_a_gap_or_a_flat_start_on_a_terrain_is_refused_clearly(plan):
    terrain = Terrain(((-2.0, 0.0, 0.0), (0.5, 5.0, 0.0)))
    ex = Executor(make_terrain_controller("open-loop", None, GOAL, terrain), plan, (0.2, *START), GOAL,
                  plant=Plant("fast", terrain=terrain))
    t = ex.trial(0, 0)
    assert t.failure == "start over a gap" and t.steps == 0 and not t.success
    with pytest.raises(ValueError, match="X, xdot, Y"):
        Executor(make_controller("open-loop", None, GOAL), plan, START, GOAL, plant=Plant("fast", terrain=terrain))
    with pytest.raises(ValueError, match="goal_x"):
        Executor(make_controller("open-loop", None, GOAL), plan, START, GOAL, plant=Plant("fast"), goal_x=3.0)


def test_every_controller_runs_on_a_terrain_plant(plan):
    """Each controller of CONTROLLERS (those of the policy's law aside: they need one) terrain-blind, and the terrain laws, on rough
    ground under pushes: a trial ends in success or with a reason; the terrain laws reach the goal beyond goal_x."""
    from service.planning.controllers import CONTROLLERS, POLICY_BLIND, TERRAIN_CONTROLLERS

    terrain = tc.rough(sigma=0.05, seed=5)
    aware = [n for n in TERRAIN_CONTROLLERS if n != POLICY_BLIND]  # (the blind policy needs a policy)
    for name in [n for n, (law, _) in CONTROLLERS.items() if law != "policy"] + aware:
        options = {"budget_ms": 20.0} if name == "nmpc" else {}
        ex = Executor(make_terrain_controller(name, None, GOAL, terrain, **options), plan, (0.0, *START), GOAL,
                      plant=Plant("fast", terrain=terrain), push_sigma=0.1, goal_x=6.0)
        t = ex.trial(0, 1)
        assert t.success or t.reason, name
        assert t.success == (not t.reason) and (t.failure is None) == t.success  # a failure always says why
        assert all(r.apex is not None for r in t.records) and t.records[0].phase == "plan"
        if name in aware:
            assert t.success, (name, t.reason)


def test_a_terrain_trial_serialises_its_steps_terrain_fields_and_reads_back():
    from service.planning.terrain_execution import TerrainTrial

    terrain = tc.rough(sigma=0.05, seed=1)
    ex = Executor(make_terrain_controller("online-foothold", None, GOAL, terrain), _empty(), (0.0, *START), GOAL,
                  plant=Plant("fast", terrain=terrain), goal_x=4.0)
    t = ex.trial(0, 0)
    d = t.model_dump(mode="json")
    assert d["failure"] is None and d["end_x"] == t.end_x and d["records"][0]["foothold"] == list(t.records[0].foothold)
    assert d["records"][0]["law_mode"] == t.records[0].law_mode and d["records"][0]["apex"] == [0.0, *START]
    assert TerrainTrial.model_validate(d) == t


def test_a_terrain_law_is_told_the_plans_next_fixed_point(plan):
    """The executor hands a terrain law the step's fixed point and the next step's: the plan's second at its first
    step, the goal's (held next) at its last, none while holding (the law then aims both steps at the goal)."""
    terrain = flat()
    controller = make_terrain_controller("nmpc", None, GOAL, terrain, budget_ms=0.0)
    seen, control_at = [], controller.law.control_at

    def recording(state, fixed_point, *, next_fixed_point=None):
        seen.append((tuple(fixed_point), None if next_fixed_point is None else tuple(next_fixed_point)))
        return control_at(state, fixed_point, next_fixed_point=next_fixed_point)

    controller.law.control_at = recording
    ex = Executor(controller, plan, (0.0, *START), GOAL, plant=Plant("fast", terrain=terrain), hold=2)
    t = ex.trial(0, 0)
    assert [r.phase for r in t.records][:2] == ["plan", "plan"] and len(seen) == t.steps
    assert seen[:2] == [((2.5, 1.3), GOAL), (GOAL, GOAL)] and all(s == (GOAL, None) for s in seen[2:])


def test_every_way_a_terrain_step_fails_has_a_label_people_read():
    # trial defect (issue 32): `hopper execute` on a terrain listed "hit_ground" among its failures, an identifier
    from service.planning.trials import FAILURE_LABELS, failures_described
    from workers.model.descent import DescentStatus
    from workers.model.status import StepStatus
    from workers.model.terrain_step import _kind

    kinds = {_kind(d, int(s)) for d in DescentStatus for s in StepStatus} - {"ok"}
    assert kinds <= set(FAILURE_LABELS) and not any("_" in FAILURE_LABELS[k] for k in kinds)
    assert failures_described({"hit_ground": 2, "pushed out of the valid states": 1}) == \
        "the body hit the ground: 2, pushed out of the valid states: 1"  # a phrase already: as it is


def test_a_flat_law_following_a_terrain_plan_measures_the_apex_over_its_next_foothold():
    # a new user's trial: the policy, measuring the apex over the last foothold, missed every stairs plan (0 %
    # without pushes) that the plan's own controls replayed at 100 %: the plan chose each control for the height
    # over the next foothold. Blind (the paper's method on a terrain, bench.terrain's baseline) it still fails.
    from service.planning.planners import PlannerConfig
    from service.planning.sampling import online_control_sampler
    from service.planning.termination import Termination
    from service.planning.terrain_planner import build_terrain_planner

    stairs = Terrain.from_segments([[-2, 0.8, 0]] + [[0.8 + 0.6 * k, 1.4 + 0.6 * k, 0.1 * (k + 1)] for k in range(4)]
                                   + [[3.2, 12, 0.4]])
    start = (0.0, 2.5, 1.4)
    planner = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), stairs, goal_x=6.0,
                                    controls=online_control_sampler())
    plan = planner.plan(start, GOAL, seed=0, termination=Termination(max_nodes=200))
    assert plan.found and len({s.foothold[1] for s in plan.steps}) > 2  # it climbs
    rates = {}
    for blind in (False, True):
        c = make_terrain_controller("online", None, GOAL, stairs, blind=blind)
        ex = Executor(c, plan, start, GOAL, plant=Plant("fast", terrain=stairs), goal_x=6.0)
        rates[blind] = ex.run(3, seed=0)[0].success_rate
    assert rates[False] == 1.0 and rates[True] < 1.0
