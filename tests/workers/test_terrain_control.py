"""The laws on a terrain: their controls land the toe on ground with the margin, checked on the plant's own
descent and against the segments here (not workers.footholds)."""

import math

import numpy as np
import pytest

from workers.model import terrain_courses as tc
from workers.model.descent import DescentStatus
from workers.model.terrain import Terrain
from workers.model.terrain_step import make_terrain_propagator
from workers.nmpc import NmpcLaw
from workers.terrain_control import PREVIEW_WIDTH, FootholdLaw, FootholdMode
from workers.terrain_laws import make_terrain_law

GOAL = (2.0, 1.3)


def edge_distance(terrain: Terrain, x: float, segment: int) -> float:
    """The foothold's distance to the nearer edge of its segment (an end no touching segment continues at the
    same height)."""
    a, b, h = terrain.segments[segment]
    d = math.inf
    if not any(e == a and abs(hh - h) < 1e-9 for _, e, hh in terrain.segments):
        d = min(d, x - a)
    if not any(s == b and abs(hh - h) < 1e-9 for s, _, hh in terrain.segments):
        d = min(d, b - x)
    return d


def assert_lands_with_margin(terrain, outcome, margin):
    assert outcome.descent.status == DescentStatus.TOUCHDOWN, outcome.reason
    assert edge_distance(terrain, outcome.descent.x, outcome.descent.segment) >= margin - 1e-9


COURSES = [("stairs 0.1", tc.stairs(step_height=0.1, seed=2)), ("stones 0.3", tc.stepping_stones(gap=0.3, seed=1)),
           ("rough 0.05", tc.rough(sigma=0.05, seed=3))]


@pytest.mark.parametrize("name,terrain", COURSES, ids=[c[0] for c in COURSES])
def test_the_foothold_aware_control_lands_on_ground_with_the_margin(name, terrain):
    law = FootholdLaw(terrain)
    plant = make_terrain_propagator(terrain, "fast")
    rng = np.random.default_rng(0)
    s, modes = (0.0, 2.0, 1.3), []
    law.start_trial()
    while s[0] < 14.0:
        s = (s[0], s[1] + 0.2 * rng.standard_normal(), s[2] + 0.2 * 0.3 * rng.standard_normal())  # pushes of 0.2
        u = law.control_at(s, GOAL)
        out = plant.propagate(s, u)
        assert_lands_with_margin(terrain, out, law.margin)
        modes.append(law.last.mode)
        assert law.last.mode != FootholdMode.NO_FOOTHOLD
        assert out.ok, out.reason
        assert law.last.next_width >= PREVIEW_WIDTH or law.last.mode == FootholdMode.PREVIEW
        s = out.next_state
    assert modes.count(FootholdMode.SOLVED) >= len(modes) // 2


def test_the_terrain_blind_online_law_trips_where_the_foothold_aware_one_does_not():
    """The control the flat law picks at the relative state trips on the riser the aware one steps onto."""
    from workers.control_laws import make_law

    from workers.model.terrain import flat

    s = (0.0, 2.0, 1.3)
    u = make_law("online", None).control((s[1], s[2]), GOAL)
    x_f = make_terrain_propagator(flat(), "fast").propagate(s, u).foothold[0]
    # a riser 0.15 m high 5 cm before where the flat law's toe lands: its toe is about 6 cm up there
    terrain = Terrain(((-2.0, x_f - 0.05, 0.0), (x_f - 0.05, 5.0, 0.15)))
    plant = make_terrain_propagator(terrain, "fast")
    blind = plant.propagate(s, u)
    aware = FootholdLaw(terrain)
    assert blind.kind == "tripped"
    assert_lands_with_margin(terrain, plant.propagate(s, aware.control_at(s, GOAL)), aware.margin)


@pytest.mark.parametrize("name,terrain,state", [("stones 0.5", tc.stepping_stones(gap=0.5, seed=2), (2.2, 2.0, 1.3)),
                                                ("stairs 0.15", tc.stairs(step_height=0.15, seed=1), (2.4, 2.0, 1.3))])
def test_nmpc_returns_a_two_step_control_with_both_footholds_on_ground(name, terrain, state):
    law = NmpcLaw(terrain, budget_ms=5.0)
    plant = make_terrain_propagator(terrain, "fast")
    u1 = law.control_at(state, GOAL)
    assert law.last.second is not None and math.isfinite(law.last.v2)
    first = plant.propagate(state, u1)
    assert_lands_with_margin(terrain, first, law.margin)
    second = plant.propagate(first.next_state, law.last.second)
    assert_lands_with_margin(terrain, second, law.margin)
    rel = (second.next_state[1], second.next_state[2] - second.descent.height)
    rel1 = (first.next_state[1], first.next_state[2] - first.descent.height)
    # the cost it reports is the pair's, re-simulated
    assert law.last.v2 == pytest.approx(law.lyapunov.at(rel, GOAL) + 0.1 * law.lyapunov.at(rel1, GOAL), rel=1e-9)


def test_with_no_ground_ahead_the_laws_answer_without_raising():
    terrain = Terrain(((-2.0, 0.3, 0.0),))  # the course ends under the toe
    for name in ("online-foothold", "nmpc"):
        law = make_terrain_law(name, terrain)
        u = law.control_at((0.2, 2.0, 1.3), GOAL)
        assert len(u) == 3 and all(math.isfinite(c) for c in u)
    assert law.last.second is None and law.last.v2 == math.inf
    with pytest.raises(ValueError, match="one of"):
        make_terrain_law("policy", terrain)


@pytest.mark.parametrize("a_end,b_start", [(0.9, 3.0), (1.0, 3.6)])
def test_the_preview_keeps_a_foothold_for_the_step_after_where_the_greedy_step_leaves_none(a_end, b_start):
    """Ground to a_end, a gap, ground from b_start: the cycle's own step from X = 0 lands before the gap, and from its
    next apex no angle reaches ground (the angles' measure there, brute force on the descent, is 0); the law's step
    lands with the margin and leaves a next apex with admissible footing and a valid relative state."""
    from workers.control_laws import make_law
    from workers.model.descent import descend

    terrain = Terrain(((-2.0, a_end, 0.0), (b_start, 10.0, 0.0)))
    plant = make_terrain_propagator(terrain, "fast")
    s = (0.0, *GOAL)
    greedy = plant.propagate(s, make_law("online", None).control(GOAL, GOAL))
    assert greedy.ok
    thetas = np.linspace(-0.5, 1.0, 1501)
    assert not any(descend(terrain, greedy.next_state, th).ok for th in thetas)
    law = FootholdLaw(terrain)
    out = plant.propagate(s, law.control_at(s, GOAL))
    assert law.last.mode == FootholdMode.PREVIEW
    assert_lands_with_margin(terrain, out, law.margin)
    landed = [th for th in thetas if descend(terrain, out.next_state, th).ok]
    assert len(landed) * (thetas[1] - thetas[0]) >= PREVIEW_WIDTH
    rel = (out.next_state[1], out.next_state[2] - out.descent.height)
    assert 0 < rel[0] < 7 and 1.0 < rel[1] < 2.0


@pytest.mark.parametrize("name,terrain", [("stones 0.5", tc.stepping_stones(gap=0.5, seed=2)),
                                          ("stairs 0.15", tc.stairs(step_height=0.15, seed=1))],
                         ids=["stones 0.5", "stairs 0.15"])
def test_the_previews_pick_is_the_one_found_with_every_candidates_footing(name, terrain):
    """PreviewGrid.choose finds the admissible angles of the next apexes in V order until the first feasible one;
    the pick and its width are those of the definition: every candidate's width found, the smallest V among the
    valid next apexes with PREVIEW_WIDTH of footing (with none, the widest valid footing)."""
    law = FootholdLaw(terrain)
    plant = make_terrain_propagator(terrain, "fast")
    rng = np.random.default_rng(1)
    s, checked = (0.0, 2.0, 1.3), 0
    law.start_trial()
    while s[0] < 8.0:
        iv = law.footholds.intervals(s)
        grid = law._grid(s, GOAL, iv).extended(law, s, GOAL, [law.control_at(s, GOAL)])
        width = law.next_width(grid.next_states)
        feasible = grid.valid & (width >= PREVIEW_WIDTH)
        want = int(np.argmin(np.where(feasible, grid.v, np.inf))) if feasible.any() else \
            int(np.argmax(np.where(grid.valid, width, -1.0) + np.where(grid.ok, 0.0, -1.0)))
        assert grid.choose(law) == (want, pytest.approx(width[want], abs=1e-12))
        checked += int(feasible.any())
        out = plant.propagate(s, law.last.control)
        assert out.ok, out.reason
        s = (out.next_state[0], out.next_state[1] + 0.2 * rng.standard_normal(), out.next_state[2])
    assert checked >= 5


def test_nmpc_on_its_gait_stays_on_it():
    """On the stairs course's flat run-up, from the goal's own gait, the NMPC's step keeps V ~ 0 on the plant: the
    cycle's passive pair is among the pairs it weighs. Random shooting alone stepped off the gait (V 1.4 after one
    step) and, never settling within 0.1 of the goal beyond X = 20, hopped on past the course's end at 25 m:
    the "missed" failures on stairs, which have no gap but the one after the last segment."""
    terrain = tc.stairs(step_height=0.1, seed=0)
    law = NmpcLaw(terrain, budget_ms=2.0)
    plant = make_terrain_propagator(terrain, "fast")
    law.start_trial()
    s = (0.0, *GOAL)
    out = plant.propagate(s, law.control_at(s, GOAL))
    assert_lands_with_margin(terrain, out, law.margin)
    s = out.next_state
    assert s[0] < 2.0 and law.lyapunov.at((s[1], s[2] - out.descent.height), GOAL) < 1e-6


@pytest.mark.parametrize("x", [(2.03, 1.31), (2.05, 1.32), (2.1, 1.3), (1.97, 1.3)])
def test_the_early_stopped_solve_meets_the_bound_in_fewer_iterations(x):
    # the law's solves aim DECAY_MARGIN inside the decay bound and stop once the bound itself holds and the MCOT
    # has settled: the control meets the bound on re-simulation, costs no less than the optimum (SLSQP run to its
    # own end on the same problem), and takes fewer iterations. How much dearer it may be is measured, not bounded
    # here: docs/results/terrain.md (the first of these states: 18 % dearer on the tight bound, a plateau SLSQP
    # later leaves)
    from dataclasses import replace

    from workers.online import OnlineSolver
    from workers.terrain_control import CONSTRAINED_MAXITER, DECAY_MARGIN, STOP_RTOL
    from workers.trajopt.slsqp import slsqp_inside_bound
    from workers.trajopt.problem import DecayProblem
    from workers.trajopt.solver import _accept, _slsqp

    stopped = 0
    for settings in (OnlineSolver().tight, OnlineSolver().paper):
        start = np.array([0.2, 0.0, 0.0])
        full = DecayProblem(GOAL, x, replace(settings, maxiter=200))
        optimum = _slsqp(full, start)
        inside = DecayProblem(GOAL, x, replace(settings, maxiter=CONSTRAINED_MAXITER,
                                               lyapunov=settings.lyapunov.tightened(DECAY_MARGIN)))
        early = slsqp_inside_bound(inside, start, DECAY_MARGIN, STOP_RTOL)
        met = _accept(full, early.x * settings.u_scale)  # the true bound, re-simulated
        if early.status != 0:  # ran out of iterations: the law's check refuses it (and tries its next start)
            assert early.nit == CONSTRAINED_MAXITER and met is None
            continue
        stopped += 1
        assert met is not None
        assert met[1][0] >= full.simulate(optimum.x * settings.u_scale)[1][0] * (1 - 1e-9)
        assert early.nit < optimum.nit
    assert stopped >= (1 if x != (1.97, 1.3) else 0)  # (1.97, 1.3): both run out (a case of the other branch)


def test_a_run_ends_as_out_of_iterations_after_its_evaluations():
    # slsqp_direct's max_evals: the run stops after that many evaluations of f and c (the law's bound on a run)
    from workers.online import OnlineSolver
    from workers.trajopt.problem import DecayProblem
    from workers.trajopt.slsqp import slsqp_direct

    s = OnlineSolver().tight
    bounds = s.bounds.scaled(s.u_scale)
    seen = []

    class Counted(DecayProblem):
        def evaluate(self, z):
            seen.append(z.tobytes())
            return super().evaluate(z)

    free = slsqp_direct(Counted(GOAL, (2.03, 1.31), s), np.array([0.2, 0.0, 0.0]), bounds, 200, s.ftol)
    n_free = len(set(seen))
    seen.clear()
    capped = slsqp_direct(Counted(GOAL, (2.03, 1.31), s), np.array([0.2, 0.0, 0.0]), bounds, 200, s.ftol, max_evals=10)
    assert free.status == 0 and n_free > 12
    assert capped.status == 9 and len(set(seen)) <= 11  # the start's and 10 more


def test_a_trials_fixed_points_are_prepared_before_its_decisions():
    # a plan's fixed points' cycles, found before the trial (some 3 ms each), not inside its first decisions there
    from workers.model.limit_cycle import fast_cycle_theta
    from workers.model.terrain import flat

    law = FootholdLaw(flat())
    fps = [(2.3137, 1.3311), (2.4729, 1.4123)]  # fixed points no other test aims at
    misses = fast_cycle_theta.cache_info().misses
    law.prepare(fps + fps)
    assert fast_cycle_theta.cache_info().misses == misses + 2  # each found once
    hits = fast_cycle_theta.cache_info().hits
    law.control_at((0.0, 2.3137, 1.3311), fps[0])  # on its gait: the cycle's own control, the cycle not found again
    assert fast_cycle_theta.cache_info().hits > hits and fast_cycle_theta.cache_info().misses == misses + 2
