"""The terrain planner's steering (service/planning/terrain_steering.py): where the ground fails the policy's
control it falls back on the footholds, and a start no step can leave is answered at once with the reason.

The gap is a new user's case: 0.6 m of no ground 0.55 m ahead of the start (0, 3, 1.3). Before the fallback
every planner's tree stayed at its start for 10,000 iterations."""

from dataclasses import replace

import numpy as np
import pytest

from service.planning.planners import PlannerConfig
from service.planning.sampling import online_control_sampler
from service.planning.space import StateValidity
from service.planning.terrain_planner import build_terrain_planner
from service.planning.terrain_steering import probe_start
from service.planning.terrain_verify import verify_terrain_plan
from service.planning.termination import Termination
from workers.footholds import MARGIN_L0
from workers.model import make_propagator
from workers.model.robot import PAPER
from workers.model.terrain import Terrain
from workers.model.terrain_step import TerrainPropagator

CONTROLS = online_control_sampler()
GAP = Terrain.from_segments([[-2, 0.55, 0], [1.15, 12, 0]])
START, GOAL, GOAL_X = (0.0, 3.0, 1.3), (3.0, 1.3), 6.0


def _planner(terrain, planner="rrt-goal"):
    return build_terrain_planner(None, PlannerConfig(planner=planner), terrain, goal_x=GOAL_X, controls=CONTROLS)


@pytest.mark.parametrize("planner", ["rrt-goal", "rrt-robust"])
def test_a_gap_just_ahead_is_crossed_on_a_foothold_clear_of_its_edge(planner):
    p = _planner(GAP, planner)
    r = p.plan(START, GOAL, seed=0, termination=Termination(max_nodes=300))
    assert r.found and r.steps[-1].next_state[0] >= GOAL_X
    x0, h0 = r.steps[0].foothold
    assert x0 >= 1.15 + MARGIN_L0 * PAPER.params.l0 - 1e-7 and h0 == 0.0  # beyond the gap, the margin kept
    assert verify_terrain_plan(r, START, GOAL, GAP, goal_x=GOAL_X).verified  # the reference path lands there too
    # without the fallback the tree never leaves the start: the test sees the steering, not luck
    p.task = replace(p.task, footholds=None)
    r = p.plan(START, GOAL, seed=0, termination=Termination(max_nodes=300, max_iterations=300))
    assert not r.found and r.tree_size == 1


def test_a_tree_falls_back_on_the_footholds_only_once_it_has_stalled(monkeypatch):
    # the gap's start fails every step of the policy: the first node comes after STALL_EXTENSIONS failures, and a
    # fallback step's angle is none the policy chose (a plan of fallback steps is harder to follow)
    import service.planning.terrain_planner as tp

    p = _planner(GAP)
    r = p.plan(START, GOAL, seed=0, termination=Termination(max_nodes=300))
    assert r.found and r.iterations > tp.STALL_EXTENSIONS
    # rough ground the policy steps over unhelped: the plan is exactly the one with the fallback off, though the
    # ground failed some of its steps (the fallback at every failure changed it: the test sees the stall rule)
    rough = Terrain.from_segments([[-2, 0.4, 0.0]] + [[0.4 + 0.5 * k, 0.9 + 0.5 * k, h] for k, h in
                                                       enumerate([0.06, -0.04, 0.1, 0.02, -0.08, 0.05, 0.0, 0.08,
                                                                  -0.03, 0.04, 0.0, 0.0])])
    plans = {}
    for k in (tp.STALL_EXTENSIONS, 10**9, 0):
        monkeypatch.setattr(tp, "STALL_EXTENSIONS", k)
        plans[k] = _planner(rough).plan(START, GOAL, seed=3, termination=Termination(max_nodes=300))
    stalled, never, eager = plans.values()
    assert stalled.found and never.found
    assert [s.control for s in stalled.steps] == [s.control for s in never.steps]
    assert [s.control for s in eager.steps] != [s.control for s in never.steps]


def test_a_start_whose_every_foothold_leaves_the_stance_below_the_leg_is_answered_at_once():
    # a 0.35 m step 0.3 m ahead: the toe cannot land before its riser, and on top the apex is 0.95 m above it
    step = Terrain.from_segments([[-2, 0.3, 0], [0.3, 12, 0.35]])
    p = _planner(step)
    r = p.plan(START, GOAL, seed=0, termination=Termination(max_nodes=300))
    assert r.status == "no_path" and r.iterations == 0 and r.tree_size == 1
    assert "h = 0.35 m" in p.blocked and "(3, 0.95)" in p.blocked and "no step can leave the start" in r.message
    # the same start on flat ground plans: the ground is the reason
    assert _planner(Terrain.from_segments([[-2, 12, 0]])).plan(START, GOAL, termination=Termination(300)).found


def test_a_start_no_toe_can_reach_ground_from_says_so():
    wide = Terrain.from_segments([[-2, 0.05, 0], [6, 12, 0]])
    p = _planner(wide)
    r = p.plan(START, GOAL, seed=0, termination=Termination(max_nodes=50))
    assert r.status == "no_path" and r.iterations == 0 and p.blocked.startswith("no touchdown angle")


def test_the_probe_counts_what_random_controls_from_a_dead_end_do():
    # a 0.209 m riser 0.766 m ahead of (0, 4.559, 1.178): some footholds on either side exist (not blocked), but
    # no control makes a valid node (a new user's sweep found it)
    up = Terrain.from_segments([[-2, 0.766, 0], [0.766, 15, 0.209]])
    p = _planner(up)
    start = (0.0, 4.559, 1.178)
    msg = probe_start(p.si, p.task, start, (PAPER.p_c_max, PAPER.p_r_max), n=400)
    assert "none makes a node" in msg
    # the same count, one control at a time on the reference path (its numbers in the message)
    rng = np.random.default_rng(0)
    u = np.c_[rng.uniform(-0.5, 1.0, 400), rng.uniform(0, PAPER.p_c_max, 400), rng.uniform(0, PAPER.p_r_max, 400)]
    ref, valid = TerrainPropagator(make_propagator("reference", PAPER.params), up), StateValidity.for_robot(PAPER)
    missed = sum(not ref.propagate(start, c).descent.ok for c in u)
    assert f"{missed} do not touch down" in msg
    nodes = [ref.propagate(start, c) for c in u]
    assert not any(o.ok and valid((start[1], o.descent.relative_y)) and valid(o.step.next_state) for o in nodes)
