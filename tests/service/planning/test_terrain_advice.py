"""Why a terrain plan whose tree left its start found no path (service/planning/terrain_advice.py): a new user's
trial had a fast start that never slowed to the goal gait before goal_x, and a tree held up short of goal_x,
both answered without advice."""

from service.planning.planners import PlannerConfig
from service.planning.sampling import online_control_sampler
from service.planning.terrain_advice import unreached_advice
from service.planning.terrain_planner import build_terrain_planner
from service.planning.termination import Termination
from workers.model.robot import PAPER
from workers.model.terrain import Terrain

CONTROLS = online_control_sampler()
FORCES = (PAPER.p_c_max, PAPER.p_r_max)


def _plan(segments, start, goal, goal_x, nodes):
    p = build_terrain_planner(None, PlannerConfig(planner="rrt-goal"), Terrain.from_segments(segments),
                              goal_x=goal_x, controls=CONTROLS)
    return p, p.plan(start, goal, seed=0, termination=Termination(max_nodes=nodes))


def test_a_tree_past_goal_x_without_the_goal_gait_is_told_to_put_goal_x_farther():
    goal = (1.0, 1.3)
    p, r = _plan([[-2, 40, 0]], (0.0, 6.5, 1.5), goal, 3.0, 40)
    assert not r.found and r.closest.short_of_goal_x == 0.0
    advice = unreached_advice(p, r, goal, FORCES)
    X, (xd, y) = r.closest.state[0], r.closest.relative_state
    assert advice.startswith('the tree passed X = 3 m ("goal_x")') and f"X = {X:.2f} m" in advice
    assert f"({xd:.2f}, {y:.2f})" in advice and 'put "goal_x" farther ahead' in advice
    assert r.closest.v_goal > p.goal_v  # the node named is out of the goal region, as the advice says


def test_a_branch_the_ground_ends_is_named_with_what_random_controls_do_there():
    # the ground ends at x = 4 and the goal is beyond 8: every branch dies at the end of the ground
    p, r = _plan([[-2, 4, 0]], (0.0, 3.0, 1.3), (3.0, 1.3), 8.0, 40)
    assert not r.found and r.closest.short_of_goal_x > 0
    advice = unreached_advice(p, r, (3.0, 1.3), FORCES)
    assert "2000 do not touch down" in advice and "none makes a node" in advice
    assert f"X = {r.closest.state[0]:.2f} m" in advice


def test_a_plan_found_or_without_a_goal_position_gets_no_such_advice():
    p, r = _plan([[-2, 40, 0]], (0.0, 2.0, 1.3), (2.0, 1.3), 3.0, 40)
    assert r.found and unreached_advice(p, r, (2.0, 1.3), FORCES) is None
