"""nmpc told the plan's next fixed point (control_at's next_fixed_point): its second step aims there, the first at
the step's own; without one (no plan, or holding a gait) its controls are what they were before the keyword. And
when no pair lands twice it steps forward, not with an arbitrary candidate."""

import numpy as np
import pytest

from service.planning.controllers import make_terrain_controller
from service.planning.execution import Executor, Plant
from service.planning.result import PlanResult
from workers.model import terrain_courses as tc
from workers.nmpc import STAGE_WEIGHT, NmpcLaw

GOAL = (2.0, 1.3)
#: nmpc's first six controls on these trials (budget 0: one round a decision; seed 0), from the law before the
#: keyword was added: stairs 0.1 (seed 0) without pushes, stones 0.3 gaps (seed 1) with pushes of sigma 0.3.
BEFORE = {
    ("stairs", 0.0): [[0.160321142147, 0.0, 0.0], [-0.0455598723355, 0.000557813168256, 2953.51622467],
                      [0.625518212036, 9895.4822242, 761.443212285], [0.159784858884, 0.0, 0.0],
                      [0.0871701061655, 258.785501322, 0.0], [0.160321142147, 0.0, 0.0]],
    ("stones", 0.3): [[0.160321142147, 0.0, 0.0], [-0.116163534145, 7473.74636897, 4263.58479144],
                      [0.251399848144, 9886.02107036, 3767.11183584], [0.2452856677, 259.889342495, 0.0],
                      [0.160321142147, 0.0, 0.0], [0.160321142147, 0.0, 0.0]],
}
TERRAINS = {"stairs": lambda: tc.stairs(step_height=0.1, seed=0), "stones": lambda: tc.stepping_stones(gap=0.3, seed=1)}


def _no_plan():
    return PlanResult(found=True, status="found", message="", n_steps=0, tree_size=1, policy_id=None, planner="none",
                      elapsed_ms=0.0, steps=[])


@pytest.mark.parametrize("course, sigma", list(BEFORE))
def test_nmpc_without_a_plan_controls_as_before(course, sigma):
    terrain = TERRAINS[course]()
    controller = make_terrain_controller("nmpc", None, GOAL, terrain, budget_ms=0.0, seed=0)
    ex = Executor(controller, _no_plan(), (0.0, *GOAL), GOAL, plant=Plant("fast", terrain=terrain), push_sigma=sigma,
                  goal_x=20.0)
    t = ex.trial(0, 0)
    got = [list(r.control) for r in t.records[:6]]
    assert np.allclose(got, BEFORE[(course, sigma)], rtol=1e-9, atol=1e-9)


def test_the_next_fixed_point_none_or_the_same_is_the_same_decision():
    terrain = tc.rough(sigma=0.05, seed=3)
    law = NmpcLaw(terrain, budget_ms=0.0, seed=4)
    s = (0.0, 2.1, 1.32)
    answers = []
    for kw in ({}, {"next_fixed_point": None}, {"next_fixed_point": tuple(GOAL)}):
        law.start_trial()
        answers.append((law.control_at(s, GOAL, **kw), law.last.second, law.last.v2))
    assert answers[0] == answers[1] == answers[2]


def _apex_rel(law, state, u):
    out = law.model.propagate(state, u)
    return out.next_state, (out.next_state[1], out.next_state[2] - out.descent.height)


def test_nmpc_aims_its_second_step_at_the_next_fixed_point():
    """From the goal's gait on flat ground, the step's fixed point the gait's own and the next one 0.8 m/s faster:
    the pair's cost is V(x_2; next) + STAGE_WEIGHT V(x_1; this), recomputed on the law's model, and its second apex
    lies far nearer the next fixed point than the pair chosen without it (which stays on the gait). Budget 0: one
    round a decision whatever the machine's load, so the same candidates every run."""
    from workers.model.terrain import flat

    law = NmpcLaw(flat(), budget_ms=0.0, seed=1)
    s, nxt = (0.0, *GOAL), (2.8, 1.3)
    L = law.lyapunov
    second = {}
    for name, kw in (("without", {}), ("with", {"next_fixed_point": nxt})):
        law.start_trial()
        u = law.control_at(s, GOAL, **kw)
        assert law.last.second is not None and law.last.rounds == 1
        s1, x1 = _apex_rel(law, s, u)
        _, x2 = _apex_rel(law, s1, law.last.second)
        aim2 = nxt if kw else GOAL
        assert law.last.v2 == pytest.approx(L.at(x2, aim2) + STAGE_WEIGHT * L.at(x1, GOAL), rel=1e-6, abs=1e-9)
        second[name] = x2
    assert L.at(second["without"], nxt) == pytest.approx(0.64, abs=1e-3)  # on the gait: (0.8 / s1)^2 from the next
    assert L.at(second["with"], nxt) < 0.1


def test_nmpc_with_no_pair_landing_twice_steps_forward():
    """Stairs 0.1 (seed 0), pushes of sigma 0.3, budget 0 (one round a decision), no plan: at step 13 (the apex
    (15.90, 1.36, 1.26)) no pair of the round landed twice and none of its first steps stayed valid. The law applied
    the round's first candidate whatever it did, (0.62, 42, 5458), and the hopper came back at xdot -4.18, X 14.79:
    backwards. Now, of the first steps that land, the least V among those moving forward: no step of the trial goes
    backwards."""
    from workers.terrain_control import FootholdMode

    terrain = TERRAINS["stairs"]()
    controller = make_terrain_controller("nmpc", None, GOAL, terrain, budget_ms=0.0, seed=0)
    ex = Executor(controller, _no_plan(), (0.0, *GOAL), GOAL, plant=Plant("fast", terrain=terrain), push_sigma=0.3,
                  goal_x=20.0)
    t = ex.trial(0, 0)
    r = t.records[13]
    assert r.apex[0] == pytest.approx(15.9036, abs=1e-3) and r.law_mode == FootholdMode.NO_FOOTHOLD
    assert r.next_apex is not None and r.next_apex[1] > 0 and r.next_apex[0] > r.apex[0]
    for r in t.records:
        assert r.next_apex is None or (r.next_apex[1] > 0 and r.next_apex[0] > r.apex[0]), r
