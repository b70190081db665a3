"""The runners table (migration 0014) on both stores: a runner's beat makes it alive for `within` seconds, a
runner that stopped beating is not alive (a killed one's row stays, stale), and one that stopped removes its row."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import update

from db.models import Runner, utcnow


def test_a_runner_is_alive_while_it_beats(store):
    assert store.runners.alive(within=10) == []
    store.runners.beat("runner a/1")
    store.runners.beat("runner b/2")
    store.runners.beat("runner a/1")  # a second beat moves its row: still one row
    alive = store.runners.alive(within=10)
    assert [r.name for r in alive] == ["runner a/1", "runner b/2"]  # the latest beat first
    assert all(r.heartbeat_at.tzinfo is not None and r.started_at <= r.heartbeat_at for r in alive)
    assert alive[0].started_at < alive[0].heartbeat_at  # its first beat stays its start
    with store.engine.begin() as c:  # b's last beat a minute ago: killed without removing its row
        c.execute(update(Runner).where(Runner.name == "runner b/2").values(heartbeat_at=utcnow() - timedelta(seconds=60)))
    assert [r.name for r in store.runners.alive(within=10)] == ["runner a/1"]
    assert len(store.runners.alive(within=120)) == 2
    store.runners.gone("runner a/1")
    assert [r.name for r in store.runners.alive(within=120)] == ["runner b/2"]


def test_0014_goes_back_and_up_and_a_cycle_stored_before_it_has_no_method(db_url):
    from sqlalchemy import inspect, text

    from db.session import downgrade
    from db.store import Store

    store = Store(db_url)
    assert store.migrate() == "0017"
    fp = store.fixed_points.upsert(xdot=3.0, y=1.5, theta_star=0.227, cycle_mcot=0.6, params={"m": 80.0},
                                   cycle_version="m/1")
    store.runners.beat("runner a/1")
    downgrade(store.engine, "0013")
    insp = inspect(store.engine)
    assert "runners" not in insp.get_table_names()
    assert "cycle_version" not in {c["name"] for c in insp.get_columns("fixed_points")}
    with store.engine.connect() as c:  # the view that reads fixed_points still reads it
        assert c.execute(text("SELECT count(*) FROM optimisation_table")).scalar() == 0
    assert store.migrate() == "0017"
    row = store.fixed_points.get(fp)
    assert (row.theta_star, row.cycle_version) == (0.227, None)  # kept, and never read as the current method's
    assert store.fixed_points.stored_cycles([(3.0, 1.5)], params={"m": 80.0}, robot_id=1, cycle_version="m/1") == {}
    store.close()
