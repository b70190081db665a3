"""The plan log's pruning on a large log, on both stores, counted with plain SQL: the anonymous log
keeps its newest `keep` plans (at most prune_every - 1 more between two prunings), never a plan made
with the token and never a plan that was executed."""

from sqlalchemy import text

from db.repositories.plans import prune_every

KEEP = 1000
#: the log before the test's own plans: anonymous plans with a token plan every seventh, in one INSERT
OLD_LOG = 5000


def test_a_large_anonymous_log_is_pruned_to_its_newest_plans(store):
    from db.models import Plan, utcnow

    request = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "planner": "rrt-goal"}
    result = {"found": True, "status": "found", "n_steps": 3}
    row = dict(request=request, result=result, policy_id=None, found=True, status="found", n_steps=3, start_xdot=2.0,
               start_y=1.3, goal_xdot=5.0, goal_y=1.3, planner="rrt-goal")
    with store.engine.begin() as c:
        c.execute(Plan.__table__.insert(), [{**row, "anonymous": i % 7 != 0, "created_at": utcnow()}
                                            for i in range(OLD_LOG)])
        old = [(r[0], r[1]) for r in c.execute(text("SELECT id, anonymous FROM plans ORDER BY id"))]
    executed = next(i for i, anon in old if anon)  # the oldest anonymous plan was executed
    store.executions.add(plan_id=executed, policy_id=None, controller="feedback", n_trials=1, success_rate=1.0,
                         parameters={}, summary={}, trials=[])
    anonymous = [i for i, anon in old if anon]
    token = [i for i, anon in old if not anon]
    every = prune_every(KEEP)
    assert every == 10
    for _ in range(3 * every):  # the log's own writes: the pruning runs on one in `every`
        anonymous.append(store.plans.add(request=request, result=result, policy_id=None, anonymous=True,
                                         keep_anonymous=KEEP))
    token.append(store.plans.add(request=request, result=result, policy_id=None, keep_anonymous=KEEP))
    with store.engine.connect() as c:
        kept_anonymous = [r[0] for r in c.execute(text("SELECT id FROM plans WHERE anonymous ORDER BY id"))]
        kept_token = [r[0] for r in c.execute(text("SELECT id FROM plans WHERE NOT anonymous ORDER BY id"))]
    newest = [i for i in kept_anonymous if i != executed]
    assert KEEP <= len(newest) < KEEP + every  # the log holds at most prune_every - 1 beyond what it keeps
    assert newest == anonymous[-len(newest):]  # the newest ones, none missing between them
    assert executed in kept_anonymous  # executed: kept however old
    assert kept_token == token  # made with the token: never pruned
    assert store.plans.count() == len(kept_anonymous) + len(kept_token)
