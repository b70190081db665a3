"""Issue 27's reproduction through the use cases, on SQLite and Postgres: a plan made with the store's policy
(trained on the paper's table) to a goal beyond the table's fixed points ends in a funnel inside the goal
region, says how many of its funnels are extrapolated, keeps that through the store, and executes with the
online controller without pushes to the goal in every trial."""

from service.planning.goal import GoalRegion
from service.planning.space import TrainingHull
from service.usecases import executions, plans
from workers.policy import load_policy


def test_the_issues_plan_ends_in_the_goal_region_and_online_reaches_it_in_every_trial(ctx, trained):
    start, goal = (3.0, 1.6), (5.5, 1.25)
    p = plans.make_plan(ctx, plans.plan_request(start=start, goal=goal, seed=300, planner="rrt-robust"))
    assert p.found
    region = GoalRegion(goal)
    assert region.reached(p.steps[-1].fixed_point) and region.reached(p.steps[-1].next_state)
    hull = TrainingHull.of(load_policy(ctx.store))
    outside = sum(not hull.contains(s.fixed_point) for s in p.steps)
    assert outside >= 1 and p.extrapolated_steps == outside
    assert plans.get_plan(ctx, p.id).extrapolated_steps == outside  # kept in the plan's stored result
    ex = executions.execute_plan(ctx, p.id, executions.ExecutionRequest(controller="online", trials=5, push_sigma=0.0,
                                                                        seed=0))
    assert ex.summary.success_rate == 1.0, [t.v_goal for t in ex.trials]
