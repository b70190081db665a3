"""Terrains in the store (issue 32, migration 0013), against SQLite and Postgres: the terrain `flat` is id 1
(workers/model/terrain.flat()'s segments), presets are stored by name once, an inline terrain once per segments,
and a plan and its executions name the terrain they ran on (NULL: flat ground, as every row before)."""

import json
import threading

import pytest
from sqlalchemy import text

from db.errors import AlreadyExists
from db.session import downgrade, upgrade
from db.store import Store
from db.terrain_spec import segments_key
from workers.model import terrain_courses
from workers.model.terrain import flat


def test_the_migration_holds_flat(store):
    rec = store.terrains.get("flat")
    assert rec.id == 1 and rec.segments == [list(s) for s in flat().segments] and rec.n_segments == 1
    assert rec.key == segments_key(flat().segments) and store.terrains.get_id(1) == rec
    # the migration's own copy of the key's rule is the module's
    assert segments_key([[0, 1, 2]]) == segments_key([[0.0, 1.0, 2.0]]) != segments_key([[0.0, 1.0, 2.5]])


def test_presets_by_name_and_inline_terrains_by_segments(store):
    stairs = terrain_courses.PRESETS["stairs"]
    a = store.terrains.named("stairs", stairs.segments, kind="stairs", options={"seed": 0})
    b = store.terrains.named("stairs", [[0, 1, 0]])  # stored once: the name finds the row
    assert a == b and a.segments == [list(s) for s in stairs.segments] and a.options == {"seed": 0}
    segs = [[0.0, 2.0, 0.0], [2.0, 4.0, 0.1]]
    c = store.terrains.inline(segs)
    assert store.terrains.inline([[0, 2, 0], [2, 4, 0.1]]) == c and c.name is None
    assert store.terrains.inline([[0.0, 2.0, 0.0], [2.0, 4.0, 0.2]]).id != c.id
    with pytest.raises(AlreadyExists):
        store.terrains.add(segs, name="stairs")
    assert [t.name for t in store.terrains.list()] == ["flat", "stairs", None, None] and store.terrains.count() == 4


def test_an_inline_terrain_with_a_stored_terrains_segments_is_that_row(store):
    # trial defect: the stairs preset's segments sent inline were stored again, as a new unnamed row
    stairs = terrain_courses.PRESETS["stairs"]
    named = store.terrains.named("stairs", stairs.segments)
    assert store.terrains.inline([list(s) for s in stairs.segments]) == named
    assert store.terrains.inline(flat().segments).id == 1  # flat's, the migration's
    early = store.terrains.inline([[-2.0, 9.0, 0.0]])  # sent inline first, then stored under a name
    late = store.terrains.add([[-2, 9, 0]], name="nine")
    assert store.terrains.inline([[-2, 9, 0]]) == late != early  # the named one: the row a user knows
    assert store.terrains.count() == 4  # flat, stairs, the unnamed nine and the named one: nothing more


def test_a_plan_and_its_execution_name_their_terrain(store):
    t = store.terrains.inline([[-5.0, 20.0, 0.0]])
    request = {"start": [0.0, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": t.id}
    pid = store.plans.add(request=request, result={"found": True, "status": "found", "n_steps": 2}, policy_id=None,
                          terrain_id=t.id)
    flat_pid = store.plans.add(request={"start": [2.0, 1.3], "goal": [5.0, 1.3]}, result={"found": False},
                               policy_id=None)
    rec = store.plans.get(pid)
    assert rec.terrain_id == t.id and rec.start == (2.0, 1.3)  # the listing's (xdot, Y) of (X, xdot, Y)
    assert store.plans.get(flat_pid).terrain_id is None
    eid = store.executions.add(plan_id=pid, policy_id=None, controller="feedback", n_trials=1, success_rate=1.0,
                               parameters={}, summary={}, trials=[])
    assert store.executions.get(eid).terrain_id == t.id  # the plan's
    assert store.terrains.usage(t.id) == {"plans": 1, "executions": 1}
    assert store.terrains.usage(1) == {"plans": 1}  # flat's: the plan stored without a terrain


def test_a_terrain_plans_listing_row_holds_its_start_x_and_goal_x(store):
    # trial defect: GET /plans showed a terrain plan's start as (xdot, Y) alone, without X or goal_x
    t = store.terrains.inline([[-5.0, 20.0, 0.0]])
    pid = store.plans.add(request={"start": [0.5, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": t.id, "goal_x": 6.0},
                          result={"found": True, "status": "found", "n_steps": 2}, policy_id=None, terrain_id=t.id)
    flat_pid = store.plans.add(request={"start": [2.0, 1.3], "goal": [5.0, 1.3]}, result={"found": False},
                               policy_id=None)
    listed = {p.id: p for p in store.plans.list()}  # a listing: no JSON read
    assert listed[pid].request is None and (listed[pid].start_x, listed[pid].goal_x) == (0.5, 6.0)
    assert listed[pid].start == (2.0, 1.3) and (listed[flat_pid].start_x, listed[flat_pid].goal_x) == (None, None)


def test_0015_fills_a_terrain_plans_start_x_and_goal_x_and_goes_back(db_url):
    store = Store(db_url)
    upgrade(store.engine, "0014")
    rows = [(1, None, {"start": [2.0, 1.3], "goal": [3.0, 1.3]}),
            (2, 1, {"start": [0.5, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": "flat", "goal_x": 4.0}),
            (3, 1, {"start": [1.5, 2.0, 1.3], "goal": [3.0, 1.3], "terrain": "flat"})]
    with store.engine.begin() as c:
        for pid, terrain_id, request in rows:
            c.execute(text("INSERT INTO plans (id, created_at, found, status, n_steps, request, result, terrain_id) "
                           "VALUES (:id, '2026-12-18 10:00:00', false, 'no_path', 0, :r, '{}', :t)"),
                      {"id": pid, "r": json.dumps(request), "t": terrain_id})
    assert store.migrate() == "0017"
    assert {p.id: (p.start_x, p.goal_x) for p in store.plans.list()} == {1: (None, None), 2: (0.5, 4.0),
                                                                           3: (1.5, None)}
    downgrade(store.engine, "0014")
    upgrade(store.engine, "0015")
    with store.engine.connect() as c:  # (the store's reads are the head's: a later column is not here yet)
        assert c.execute(text("SELECT start_x FROM plans WHERE id = 2")).scalar() == 0.5
    store.close()


def test_0017_fills_each_plans_elapsed_ms_from_its_result_and_goes_back(db_url):
    # `hopper plans list` shows each plan's planning time: a column, as a listing reads no JSON
    store = Store(db_url)
    upgrade(store.engine, "0016")
    with store.engine.begin() as c:
        for pid, result in ((101, {"found": True, "elapsed_ms": 12.5}), (102, {})):  # (ids past the new plan's)
            c.execute(text("INSERT INTO plans (id, created_at, found, status, n_steps, request, result) "
                           "VALUES (:id, '2026-12-18 10:00:00', false, 'no_path', 0, '{}', :r)"),
                      {"id": pid, "r": json.dumps(result)})
    assert store.migrate() == "0017"
    assert {p.id: p.elapsed_ms for p in store.plans.list()} == {101: 12.5, 102: None}
    pid = store.plans.add(request={}, result={"found": False, "elapsed_ms": 3.25}, policy_id=None)
    assert next(p for p in store.plans.list() if p.id == pid).elapsed_ms == 3.25  # a new plan's, from its result
    downgrade(store.engine, "0016")
    upgrade(store.engine, "0017")
    assert store.plans.get(101).elapsed_ms == 12.5 and store.plans.get(pid).elapsed_ms == 3.25
    store.close()


def test_0013_goes_back_and_up(db_url):
    store = Store(db_url)
    upgrade(store.engine, "0012")
    with store.engine.begin() as c:
        c.execute(text("INSERT INTO plans (id, created_at, found, status, n_steps, request, result) "
                       "VALUES (1, '2026-12-17 10:00:00', false, 'no_path', 0, '{}', '{}')"))
    assert store.migrate() == "0017"
    assert store.plans.get(1).terrain_id is None and store.terrains.get("flat").id == 1
    downgrade(store.engine, "0012")
    with store.engine.connect() as c:
        cols = {r[1] for r in c.execute(text("PRAGMA table_info(plans)"))} if store.dialect == "sqlite" else \
            {r[0] for r in c.execute(text("SELECT column_name FROM information_schema.columns WHERE table_name = 'plans' "
                                          "AND table_schema = current_schema()"))}
    assert "terrain_id" not in cols and "robot_id" in cols
    assert store.migrate() == "0017" and store.plans.get(1) is not None


def test_a_terrain_is_deleted_only_when_nothing_ran_on_it(store):
    used, free = store.terrains.inline([[-5.0, 20.0, 0.0]]), store.terrains.inline([[-5.0, 9.0, 0.0]])
    pids = [store.plans.add(request={"terrain": used.id}, result={"found": False}, policy_id=None, terrain_id=used.id)
            for _ in range(3)]
    assert store.terrains.delete(used.id, shown=2) == {"plans": pids[:2]} and store.terrains.get_id(used.id) == used
    assert store.terrains.delete(free.id) == {} and store.terrains.get_id(free.id) is None
    assert store.terrains.delete(free.id) is None and store.terrains.count() == 2


def test_the_same_new_inline_terrain_stored_at_once_by_two_stores_is_one_row(db_url, monkeypatch):
    # trial defect (issue 32): two requests storing the same new inline terrain each stored a row (a look-up found
    # none for either, then each inserted): the unique key (migration 0016) lets one insert, the other reads it back
    from db.repositories.terrains import TerrainRepository

    stores = [Store(db_url, retry_seconds=30) for _ in range(2)]  # two engines: two processes' connections
    for s in stores:
        s.migrate()
    both_looked, find = threading.Barrier(2, timeout=30), TerrainRepository.find

    def find_then_wait(self, segments):
        found = find(self, segments)
        both_looked.wait()  # neither inserts before both have found nothing: the race, every run
        return found

    monkeypatch.setattr(TerrainRepository, "find", find_then_wait)
    segs = [[-2.0, 7.0, 0.0], [7.0, 9.0, 0.1]]
    answers, errors = [], []

    def store_it(s):
        try:
            answers.append(s.terrains.inline(segs))
        except Exception as exc:  # noqa: BLE001 (shown by the assertion below)
            errors.append(exc)

    threads = [threading.Thread(target=store_it, args=(s,)) for s in stores]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    monkeypatch.undo()
    assert not errors and len(answers) == 2 and answers[0] == answers[1], (errors, answers)
    with stores[0].engine.connect() as c:
        rows = c.execute(text("SELECT id FROM terrains WHERE key = :k"), {"k": segments_key(segs)}).scalars().all()
    assert rows == [answers[0].id]
    assert stores[1].terrains.add(segs).id == answers[0].id  # unnamed again (POST /terrains twice): that row
    named = stores[1].terrains.add(segs, name="nine")  # a name may have an unnamed row's segments
    assert named.id != answers[0].id and stores[0].terrains.inline(segs) == named
    for s in stores:
        s.close()


def test_0016_merges_unnamed_rows_of_one_key_into_the_lowest_id_and_goes_back(db_url):
    store = Store(db_url)
    upgrade(store.engine, "0015")
    dup, other = [[-2.0, 5.0, 0.0]], [[-2.0, 6.0, 0.0]]
    with store.engine.begin() as c:  # what 0015 let two racing requests store: 2, 3 and 4 of one ground
        for tid, name, segs in [(2, None, dup), (3, None, dup), (4, None, dup), (5, "five", dup), (6, None, other)]:
            c.execute(text("INSERT INTO terrains (id, name, key, n_segments, segments, description, created_at) "
                           "VALUES (:id, :n, :k, 1, :s, '', '2026-12-18 10:00:00')"),
                      {"id": tid, "n": name, "k": segments_key(segs), "s": json.dumps(segs)})
        for pid, tid in [(1, 3), (2, 4), (3, 6), (4, None), (5, 5)]:
            c.execute(text("INSERT INTO plans (id, created_at, found, status, n_steps, request, result, terrain_id) "
                           "VALUES (:id, '2026-12-18 10:00:00', false, 'no_path', 0, '{}', '{}', :t)"),
                      {"id": pid, "t": tid})
        for eid, pid, tid in [(1, 1, 3), (2, 2, 4), (3, 3, 6)]:
            c.execute(text("INSERT INTO executions (id, created_at, plan_id, controller, n_trials, success_rate, "
                           "parameters, summary, trials, terrain_id) VALUES (:e, '2026-12-18 10:00:00', :p, "
                           "'feedback', 1, 1.0, '{}', '{}', '[]', :t)"), {"e": eid, "p": pid, "t": tid})
        if store.dialect == "postgresql":  # ids were given: the sequence must not hand them out again
            c.execute(text("SELECT setval(pg_get_serial_sequence('terrains', 'id'), 6)"))
    assert store.migrate() == "0017"
    assert [(t.id, t.name) for t in store.terrains.list()] == [(1, "flat"), (2, None), (5, "five"), (6, None)]
    assert {p: store.plans.get(p).terrain_id for p in range(1, 6)} == {1: 2, 2: 2, 3: 6, 4: None, 5: 5}
    assert {e: store.executions.get(e).terrain_id for e in range(1, 4)} == {1: 2, 2: 2, 3: 6}
    assert store.terrains.usage(2) == {"plans": 2, "executions": 2}
    assert store.terrains.inline(dup).id == 5 and store.terrains.add(dup).id == 2  # the named first; unnamed: 2
    downgrade(store.engine, "0015")
    assert store.terrains.add(dup).id not in (2, 5)  # no unique key below 0016: a second unnamed row
    assert store.migrate() == "0017" and store.terrains.count() == 4  # merged again
    store.close()
