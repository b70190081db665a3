"""The plan use cases, once, against SQLite and Postgres."""

import pytest
from pydantic import ValidationError

from service.usecases import plans
from service.usecases.errors import NotFound, Unavailable


def test_no_policy_is_unavailable(ctx):
    with pytest.raises(Unavailable, match="no policy has been trained yet"):
        plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3)))


@pytest.mark.parametrize("body,message", [
    ({"start": (2, 1.3), "goal": (9, 1.3)}, "lies outside the planning box"),
    ({"start": (2, 1.0), "goal": (5, 1.3)}, "not above the limit 1 m"),
    ({"start": (2, 1.3), "goal": (5, 1.3), "seed": -1}, "greater than or equal to 0"),
    ({"start": (2, 1.3), "goal": (5, 1.3), "time_budget_ms": 20_000}, "less than or equal to 10000"),
])
def test_requests_are_checked(body, message):
    with pytest.raises(ValidationError, match=message):
        plans.PlanRequest(**body)


def test_plan_logged_and_read_back_its_tree_stored_only_when_asked(ctx, trained):
    out = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=3, verify=True))
    assert out.found and out.verification.verified and out.tree is None and out.policy_id == trained.policy_id
    back = plans.get_plan(ctx, out.id, include_tree=True)
    assert back.steps == out.steps and back.request["start"] == [2.0, 1.3]
    assert back.tree is None  # not asked for: not stored
    asked = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=3, include_tree=True))
    assert asked.steps == out.steps and len(asked.tree) == asked.tree_size
    stored = plans.get_plan(ctx, asked.id, include_tree=True)
    assert stored.tree == asked.tree and not stored.tree_truncated
    for p in (out.id, asked.id):  # drawn with or without its tree
        assert plans.plan_figure(ctx, p)[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(NotFound):
        plans.get_plan(ctx, out.id + 100)


def test_a_stored_tree_is_capped_and_still_a_tree(ctx, trained):
    ctx.settings = ctx.settings.model_copy(update={"plan_tree_max_nodes": 5})
    out = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(6.5, 1.9), seed=0, include_tree=True))
    assert out.tree_size > 5 and len(out.tree) == out.tree_size  # the answer holds all of it
    stored = plans.get_plan(ctx, out.id, include_tree=True)
    assert len(stored.tree) == 5 and stored.tree_truncated
    assert all(-1 <= n.parent < i for i, n in enumerate(stored.tree))  # every parent among the kept nodes


def test_the_anonymous_plan_log_keeps_its_newest_and_every_executed_plan(ctx, trained):
    from service.usecases import executions

    ctx.settings = ctx.settings.model_copy(update={"plan_log_max": 3})
    req = lambda s: plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=s, planner="rrt-robust")
    executed = plans.make_plan(ctx, req(0), anonymous=True).id
    executions.execute_plan(ctx, executed, executions.ExecutionRequest(trials=1, plant="fast"))
    operator = plans.make_plan(ctx, req(1)).id  # with the token (or from the CLI): never pruned
    anonymous = [plans.make_plan(ctx, req(s), anonymous=True).id for s in range(2, 8)]
    kept = {p.id for p in plans.list_plans(ctx, plans.PlansQuery(limit=100)).items}
    assert kept == {executed, operator, *anonymous[-3:]}


def test_the_anonymous_plan_log_is_bounded_in_bytes_newest_first(ctx, trained):
    """HOPPER_PLAN_LOG_MAX_BYTES: anonymous plans with their trees are pruned by weight, oldest first,
    whatever the count allows; a plan made with the token is not weighed, nor pruned."""
    from sqlalchemy import text

    req = lambda s: plans.PlanRequest(start=(2, 1.3), goal=(6.5, 1.9), seed=s, include_tree=True)
    ctx.settings = ctx.settings.model_copy(update={"plan_log_max": 100})  # pruned on every plan, by count never
    operator = plans.make_plan(ctx, req(0)).id
    anonymous = [plans.make_plan(ctx, req(s), anonymous=True).id for s in range(1, 8)]
    with ctx.store.engine.connect() as c:
        weight = dict(c.execute(text("SELECT id, payload_bytes FROM plans")).all())
    assert min(weight[i] for i in anonymous) > 10_000  # stored trees
    budget = sum(weight[i] for i in anonymous[-3:]) + weight[anonymous[-4]] // 2  # the newest 3 and a half
    ctx.settings = ctx.settings.model_copy(update={"plan_log_max_bytes": budget})
    last = plans.make_plan(ctx, req(8), anonymous=True).id
    with ctx.store.engine.connect() as c:
        weight[last] = c.execute(text("SELECT payload_bytes FROM plans WHERE id = :i"), {"i": last}).scalar_one()
    expected, held = [], 0
    for i in reversed(anonymous + [last]):  # newest first, while they fit
        if held + weight[i] > budget:
            break
        held += weight[i]
        expected.append(i)
    kept = {p.id for p in plans.list_plans(ctx, plans.PlansQuery(limit=100)).items}
    assert kept == {operator, *expected} and 2 <= len(expected) <= 4
    assert ctx.store.plans.anonymous_bytes() == held <= budget


def test_plans_are_paged(ctx, trained):
    ids = [plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(5, 1.3), seed=s)).id for s in range(3)]
    failed = plans.make_plan(ctx, plans.plan_request(start=(2, 1.3), goal=(6.5, 1.9), max_nodes=1, planner="rrt"))
    assert not failed.found and failed.closest is not None
    page = plans.list_plans(ctx, plans.PlansQuery(limit=2, offset=1))
    assert page.total == 4 and [p.id for p in page.items] == [ids[2], ids[1]]
    assert plans.list_plans(ctx, plans.PlansQuery(found=False)).total == 1
    assert plans.plan_figure(ctx, failed.id)[:4] == b"\x89PNG"  # a failed plan is drawn too


def test_a_plan_not_found_from_inside_the_margin_says_so_and_keeps_saying_it(ctx, trained):
    # (6.9, 1.5) lies 0.1 m/s from the box's edge, inside rrt-robust's margin: none of its steps may land there
    near_edge = plans.plan_request(start=(6.9, 1.5), goal=(5.0, 1.5), planner="rrt-robust", max_nodes=50)
    out = plans.make_plan(ctx, near_edge)
    assert not out.found and out.advice is not None
    assert "the start lies within the margin" in out.advice and '"clearance"' in out.advice
    assert '"margin": true' in out.advice and "--" not in out.advice  # REST's fields (the CLI says its flags)
    assert plans.get_plan(ctx, out.id).advice == out.advice  # stored with the plan, read back
    # the same start without a margin: no such advice (found or not, nothing about a margin)
    free = plans.make_plan(ctx, plans.plan_request(start=(6.9, 1.5), goal=(5.0, 1.5), planner="rrt-goal",
                                                   max_nodes=50))
    assert free.advice is None or "margin" not in free.advice
    # a start well inside the box: none either
    inside = plans.make_plan(ctx, plans.plan_request(start=(3.0, 1.5), goal=(5.0, 1.5), planner="rrt-robust",
                                                     max_nodes=50))
    assert inside.advice is None or "margin" not in inside.advice
