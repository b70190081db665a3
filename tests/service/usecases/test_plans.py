"""The plan use cases, once, against SQLite and Postgres."""

import pytest
from pydantic import ValidationError

from service.usecases import plans
from service.usecases.errors import NotFound, Unavailable


def test_no_policy_is_unavailable(ctx):
    with pytest.raises(Unavailable, match="no policy has been trained yet"):
        plans.make_plan(ctx, plans.PlanRequest(start=(2, 1.3), goal=(5, 1.3)))


@pytest.mark.parametrize("body,message", [
    ({"start": (2, 1.3), "goal": (9, 1.3)}, "lies outside the planning box"),
    ({"start": (2, 1.0), "goal": (5, 1.3)}, "not above the limit 1 m"),
    ({"start": (2, 1.3), "goal": (5, 1.3), "seed": -1}, "greater than or equal to 0"),
    ({"start": (2, 1.3), "goal": (5, 1.3), "time_budget_ms": 20_000}, "less than or equal to 10000"),
])
def test_requests_are_checked(body, message):
    with pytest.raises(ValidationError, match=message):
        plans.PlanRequest(**body)


def test_plan_logged_with_its_tree_and_read_back(ctx, trained):
    out = plans.make_plan(ctx, plans.PlanRequest(start=(2, 1.3), goal=(5, 1.3), seed=3, verify=True))
    assert out.found and out.verification.verified and out.tree is None and out.policy_id == trained.policy_id
    back = plans.get_plan(ctx, out.id, include_tree=True)
    assert back.steps == out.steps and back.request["start"] == [2.0, 1.3]
    assert back.tree is not None and len(back.tree) == out.tree_size  # stored with every plan
    png = plans.plan_figure(ctx, out.id)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(NotFound):
        plans.get_plan(ctx, out.id + 100)


def test_plans_are_paged(ctx, trained):
    ids = [plans.make_plan(ctx, plans.PlanRequest(start=(2, 1.3), goal=(5, 1.3), seed=s)).id for s in range(3)]
    failed = plans.make_plan(ctx, plans.PlanRequest(start=(2, 1.3), goal=(6.5, 1.9), max_nodes=1, planner="rrt"))
    assert not failed.found and failed.closest is not None
    page = plans.list_plans(ctx, plans.PlansQuery(limit=2, offset=1))
    assert page.total == 4 and [p.id for p in page.items] == [ids[2], ids[1]]
    assert plans.list_plans(ctx, plans.PlansQuery(found=False)).total == 1
    assert plans.plan_figure(ctx, failed.id)[:4] == b"\x89PNG"  # a failed plan is drawn too
