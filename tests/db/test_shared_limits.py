"""The store's counts that every API worker process shares (migration 0009), on both stores: rate-limit
windows (an atomic increment per bucket, client and window; a sliding window over them; old windows
dropped), revoked dashboard sessions (kept until they would have expired), and the anonymous plan log
bounded in bytes."""

import json

import pytest
from sqlalchemy import inspect, text

from db.repositories.plans import payload_bytes, prune_every
from db.repositories.rate_counts import sliding_count, wait_for_place
from db.store import Store
from tests.db.racing import race_two_engines

T0 = 1_800_000_000  # a window start of 60 s (divisible by 60)


def test_a_window_lets_its_amount_through_and_a_refusal_is_not_counted(store):
    counts = store.rate_counts
    got = [counts.hit("plan", "203.0.113.5", amount=3, period=60, now=T0 + 1 + i).allowed for i in range(5)]
    assert got == [True, True, True, False, False]
    refused = counts.hit("plan", "203.0.113.5", amount=3, period=60, now=T0 + 10)
    assert not refused.allowed and 50 <= refused.retry_after <= 60 + 60  # in the next window, once weighted down
    assert not counts.peek("plan", "203.0.113.5", amount=3, period=60, now=T0 + 10).allowed
    with store.engine.connect() as c:  # the refusals were not counted: the window holds the 3 let through
        assert c.execute(text("SELECT count FROM rate_counts")).scalar_one() == 3
    # another client, another bucket: counted apart
    assert counts.hit("plan", "203.0.113.6", amount=3, period=60, now=T0 + 10).allowed
    assert counts.hit("figure", "203.0.113.5", amount=3, period=60, now=T0 + 10).allowed


def test_the_window_slides_over_the_previous_one():
    # 3 in the previous window, 20 s into this one: 2/3 of them still inside the sliding window
    assert sliding_count(3, 0, 20, 60) == 2.0 and sliding_count(3, 1, 60, 60) == 1
    assert wait_for_place(3, 0, 20, 60, amount=3) == pytest.approx(0)  # 2 + 1 <= 3 already
    assert wait_for_place(3, 0, 0, 60, amount=3) == pytest.approx(20)  # 3 weighted to 2 takes 20 s
    assert wait_for_place(0, 3, 10, 60, amount=3) == pytest.approx(50 + 20)  # this window's end, then 20 s


def test_a_burst_across_a_window_boundary_gets_no_second_amount(store):
    """A fixed window would let 3 through at 0:59 and 3 more at 1:00; the sliding one does not."""
    counts = store.rate_counts
    before = [counts.hit("plan", "c", amount=3, period=60, now=T0 + 59.5).allowed for _ in range(3)]
    after = [counts.hit("plan", "c", amount=3, period=60, now=T0 + 60.5).allowed for _ in range(3)]
    assert before == [True] * 3 and after == [False] * 3
    assert counts.hit("plan", "c", amount=3, period=60, now=T0 + 60 + 21).allowed  # 3 x 39/60 + 1 <= 3


def test_two_processes_hitting_at_once_let_exactly_the_amount_through(db_url):
    """Two engines (as two worker processes have) and eight threads race for 3 places."""
    allowed = race_two_engines(db_url, lambda store, k: store.rate_counts.hit("plan", "203.0.113.5", amount=3,
                                                                            period=3600).allowed, calls=5)
    assert len(allowed) == 40 and allowed.count(True) == 3


def test_windows_no_longer_read_are_dropped(store):
    counts = store.rate_counts
    for i in range(5):
        counts.hit("plan", f"client-{i}", amount=3, period=60, now=T0 + 1)
    assert counts.count() == 5
    counts.hit("plan", "someone", amount=3, period=60, now=T0 + 60 + 1)  # still read as the previous window
    assert counts.count() == 6
    counts.hit("plan", "someone-else", amount=3, period=60, now=T0 + 120 + 1)  # T0's window is read no more
    assert counts.count() == 2


def test_a_revoked_session_is_kept_until_it_would_have_expired(store):
    sessions = store.revoked_sessions
    sessions.revoke("sid-a", expires_at=T0 + 100, now=T0)
    sessions.revoke("sid-a", expires_at=T0 + 100, now=T0)  # twice: one row
    assert sessions.is_revoked("sid-a") and not sessions.is_revoked("sid-b") and sessions.count() == 1
    sessions.revoke("sid-b", expires_at=T0 + 500, now=T0 + 101)  # sid-a's session has expired: dropped
    assert not sessions.is_revoked("sid-a") and sessions.is_revoked("sid-b") and sessions.count() == 1


REQUEST = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "planner": "rrt-goal"}


def _result(nodes: int) -> dict:
    tree = [{"state": [2.0 + i / 1000, 1.3], "parent": i - 1, "fixed_point": [3.0, 1.5]} for i in range(nodes)]
    return {"found": True, "status": "found", "n_steps": 3, "tree": tree}


def test_the_anonymous_log_is_bounded_in_bytes_newest_first(store):
    """Plans of three weights; the log keeps the newest that fit the budget (at most prune_every - 1
    beyond it), never a plan made with the token, never one that was executed, whatever the count allows."""
    weights = [payload_bytes(REQUEST, _result(n)) for n in (0, 50, 400)]
    budget = 40 * weights[2]
    keep_count = 10_000  # the count bound allows them all
    every = prune_every(keep_count)
    executed = store.plans.add(request=REQUEST, result=_result(400), policy_id=None, anonymous=True,
                               keep_anonymous=keep_count, keep_anonymous_bytes=budget)
    store.executions.add(plan_id=executed, policy_id=None, controller="feedback", n_trials=1, success_rate=1.0,
                         parameters={}, summary={}, trials=[])
    token = store.plans.add(request=REQUEST, result=_result(400), policy_id=None, keep_anonymous=keep_count,
                            keep_anonymous_bytes=budget)
    anonymous = []
    for i in range(3 * every):
        anonymous.append(store.plans.add(request=REQUEST, result=_result((0, 50, 400)[i % 3]), policy_id=None,
                                         anonymous=True, keep_anonymous=keep_count, keep_anonymous_bytes=budget))
    with store.engine.connect() as c:
        rows = c.execute(text("SELECT id, anonymous, payload_bytes FROM plans ORDER BY id")).all()
    kept = {r[0]: r[2] for r in rows}
    assert executed in kept and token in kept
    newest = [i for i in anonymous if i in kept]
    assert newest == anonymous[-len(newest):]  # the newest ones, none missing between them
    held = sum(kept[i] for i in newest)
    assert held == store.plans.anonymous_bytes()
    # within the budget at the last pruning, and at most every - 1 plans (of at most weights[2]) since
    assert budget - weights[2] < held <= budget + (every - 1) * weights[2]
    assert len(newest) < len(anonymous)
    assert all(kept[i] == w for i, w in zip(anonymous, [weights[k % 3] for k in range(len(anonymous))]) if i in kept)


def test_0009_weighs_the_plans_already_logged_and_goes_back(db_url):
    from db.session import current_revision, downgrade, upgrade

    store = Store(db_url)
    upgrade(store.engine, "0008")
    result = _result(30)
    with store.engine.begin() as c:
        c.execute(text("INSERT INTO plans (id, created_at, found, status, n_steps, request, result, anonymous) "
                       "VALUES (1, :t, :f, 'found', 3, :r, :res, :a)"),
                  {"t": "2026-12-16 10:00:00", "f": True, "a": True, "r": json.dumps(REQUEST),
                   "res": json.dumps(result)})
    assert store.migrate() == "0017"
    stored = store.plans.get(1)
    with store.engine.connect() as c:
        weighed = c.execute(text("SELECT payload_bytes FROM plans WHERE id = 1")).scalar_one()
    # what the database holds of the two texts (Postgres' json keeps them as written)
    assert weighed == len(json.dumps(REQUEST)) + len(json.dumps(result))
    assert stored.result == result
    downgrade(store.engine, "0008")
    assert current_revision(store.engine) == "0008"
    assert "rate_counts" not in inspect(store.engine).get_table_names()
    store.close()
