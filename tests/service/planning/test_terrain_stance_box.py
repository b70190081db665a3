"""The stance a terrain plan's step starts from, relative to the foothold it lands on (the state the policy chose
its control at and the funnel's domain), lies in the planning box, as does each node relative to the ground it
left (trial defect 4: going down stairs the apex 2 m above its ground was 2.16 m above the foothold). Each
step's control is the online law's (no trained policy needed)."""

import numpy as np
import pytest

from service.planning.planners import PlannerConfig
from service.planning.sampling import online_control_sampler
from service.planning.space import StateValidity
from service.planning.terrain_planner import build_terrain_planner
from service.planning.terrain_verify import box_advice, verify_terrain_plan
from service.planning.termination import Termination
from workers.model import make_propagator
from workers.model import terrain_courses as tc
from workers.model.robot import PAPER
from workers.model.terrain import Terrain
from workers.model.terrain_step import TerrainPropagator

CONTROLS = online_control_sampler()
VALID = StateValidity.for_robot(PAPER)  # the box [0, 7] x [1, 2], above l0
#: the trial's terrain: six 0.08 m steps down, treads 0.8 m, from x = 2
DOWN6 = Terrain.from_segments([[-2.0, 2.0, 0.0]] + [[2.0 + 0.8 * i, 2.8 + 0.8 * i, -0.08 * (i + 1)] for i in range(6)]
                              + [[6.8, 11.8, -0.48]])


def _stances(tree):
    """Every edge of the tree: the parent's (xdot, Y - h) over the child's foothold h, and the child's
    relative state (xdot', Y' - h)."""
    out = []
    for node in tree[1:]:
        X, xdot, Y = tree[node.parent].state
        out.append(((xdot, Y - node.foothold[1]), (node.state[1], node.state[2] - node.foothold[1])))
    return out


def _check(r):
    for s in r.steps:
        assert VALID(s.relative_state), ("stance outside the box", s.relative_state, s.foothold)
        assert VALID(s.next_relative), ("node outside the box", s.next_relative)
        assert s.relative_state[1] == pytest.approx(s.state[2] - s.foothold[1], abs=1e-12)
    edges = _stances(r.tree)
    for stance, node in edges:
        assert VALID(stance), ("a tree edge's stance outside the box", stance)
    return len(edges)


def test_the_trials_case_keeps_every_stance_in_the_box():
    p = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), DOWN6, goal_x=8.0, controls=CONTROLS)
    r = p.plan((0.0, 6.9, 2.0), (6.5, 1.9), seed=0, termination=Termination(max_nodes=300, time_budget_ms=2000))
    _check(r)
    # at 6.9 m/s from X = 0 every touchdown angle lands past the top tread's end at 2 m, at least 0.08 m down:
    # 2.08 m above the foothold, above the box; no step may leave the start
    assert not r.found and r.tree_size == 1


@pytest.mark.parametrize("seed", range(4))
def test_down_stairs_plans_keep_every_stance_in_the_box(seed):
    rng = np.random.default_rng(seed)
    terrain = tc.stairs(step_height=float(rng.uniform(0.05, 0.2)), tread=float(rng.uniform(0.4, 1.0)),
                        direction="down", length=12.0)
    p = build_terrain_planner(None, PlannerConfig(planner=["rrt-goal", "rrt", "sst", "rrt-goal"][seed]), terrain,
                              goal_x=8.0, controls=CONTROLS)
    edges = found = 0
    for k in range(3):  # high starts and goals: where a drop takes the stance above the box's top
        start = (0.0, float(rng.uniform(1.0, 5.0)), float(rng.uniform(1.7, 2.0)))
        goal = (float(rng.uniform(1.0, 5.0)), float(rng.uniform(1.6, 1.9)))
        r = p.plan(start, goal, seed=k, termination=Termination(max_nodes=150, time_budget_ms=1500))
        edges += _check(r)
        if r.found:
            found += 1
            v = verify_terrain_plan(r, start, goal, terrain, goal_x=8.0)
            assert v.verified, v.reason
    assert edges > 0


def test_verification_flags_a_stance_outside_the_box():
    # the trial's plan (made before the planners checked the stance): its first step falls 0.16 m to the second
    # tread, 2.16 m above that foothold, above the box's top at 2 m
    from service.planning.terrain_planner import TerrainPlanResult, TerrainPlanStep

    start, goal = (0.0, 6.9, 2.0), (6.5, 1.9)
    controls = [(0.23838738099861811, 9999.586702475055, 7260.284446928878),
                (0.21829802648085428, 9999.160228627212, 7676.052832962782)]
    ref = TerrainPropagator(make_propagator("reference", PAPER.params), DOWN6)
    x, steps = start, []
    for u in controls:
        out = ref.propagate(x, u)
        assert out.ok
        steps.append(TerrainPlanStep(state=x, relative_state=(x[1], out.descent.relative_y), foothold=out.foothold,
                                     fixed_point=goal, control=u, next_state=out.next_state,
                                     next_relative=out.step.next_state, v_next=0.0, v_goal=0.0, funnel_level=1.0,
                                     mcot=out.mcot, distance_m=out.distance, energy_j=out.energy))
        x = out.next_state
    assert steps[0].foothold[1] == pytest.approx(-0.16) and steps[0].relative_state[1] == pytest.approx(2.16)
    assert x[0] >= 8.0  # it does reach the goal position
    r = TerrainPlanResult(found=True, status="found", message="", n_steps=2, tree_size=3, iterations=2, steps=steps,
                          policy_id=None, planner="rrt-goal", elapsed_ms=0.0)
    v = verify_terrain_plan(r, start, goal, DOWN6, goal_x=8.0)
    assert not v.verified and v.reason.startswith("step 1 outside the valid states: the stance it starts from")
    assert "(6.9, 2.16)" in v.reason
    assert box_advice(v).startswith(v.reason) and "do not execute" in box_advice(v)
    assert box_advice(verify_terrain_plan(r.model_copy(update={"steps": steps[:1]}), start, goal, DOWN6)) is not None
