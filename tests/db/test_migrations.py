"""Migration 0003 on a store holding rows written under 0002: every value survives under its new
name, policies.trained_on is filled from meta, the view gains its columns; and back down again."""

import json

from sqlalchemy import inspect, text

from db.session import current_revision, downgrade, upgrade
from db.store import Store


def _columns(engine, table: str) -> set[str]:
    return {c["name"] for c in inspect(engine).get_columns(table)}


def _rows_under_0002(engine) -> None:
    """What a 0002 store held: written with the old column names, as that code wrote them."""
    meta = json.dumps({"trained_on": {"job_ids": [1], "n_rows": 2}})
    with engine.begin() as c:
        c.execute(text("INSERT INTO jobs (id, kind, status, parameters, n_total, n_done, n_failed, created_at, "
                       "updated_at) VALUES (1, 'optimise', 'completed', '{}', 2, 2, 1, :t, :t), "
                       "(2, 'train', 'completed', '{}', 0, 0, 0, :t, :t)"), {"t": "2026-12-13 10:00:00"})
        c.execute(text("INSERT INTO fixed_points (id, xdot, y, theta_star, mcot, params_key, params, created_at) "
                       "VALUES (1, 3.5, 1.3, 0.2, 0.61, 'k', '{}', :t)"), {"t": "2026-12-13 10:00:00"})
        for i, (feasible, mcot, level) in enumerate([(True, 0.7, 0.0), (False, None, 0.25)]):
            c.execute(text("INSERT INTO samples (job_id, fixed_point_id, ic_index, level, angle_index, xdot, y, theta, "
                           "p_c, p_r, v_k, mcot, feasible, status, message, nit, nfev, solve_time, created_at) "
                           "VALUES (1, 1, :i, :lv, :i, 3.4, 1.25, 0.2, 0, 10, :lv, :m, :f, :st, 'm', 1, 1, 0.1, :t)"),
                      {"i": i, "lv": level, "m": mcot, "f": feasible, "st": "solved" if feasible else "infeasible",
                       "t": "2026-12-13 10:00:00"})
        c.execute(text("INSERT INTO policies (id, created_at, job_id, sha256, n_rows, meta, checkpoint, valid) "
                       "VALUES (1, :t, 2, 'abc', 2, :meta, :blob, :v)"),
                  {"t": "2026-12-13 10:00:00", "meta": meta, "blob": b"\x00\x01", "v": True})
        c.execute(text("INSERT INTO plans (id, created_at, policy_id, found, status, n_steps, request, result) "
                       "VALUES (1, :t, 1, :f, 'found', 3, '{}', '{}')"), {"t": "2026-12-13 10:00:00", "f": True})


def test_0003_keeps_every_value_under_its_new_name_and_goes_back(db_url):
    store = Store(db_url)
    engine = store.engine
    upgrade(engine, "0002")
    _rows_under_0002(engine)

    assert store.migrate() == "0017"
    assert {"n_infeasible"} <= _columns(engine, "jobs") and "n_failed" not in _columns(engine, "jobs")
    assert "cycle_mcot" in _columns(engine, "fixed_points") and "step_mcot" in _columns(engine, "samples")
    assert {"train_job_id", "trained_on"} <= _columns(engine, "policies")
    job = store.jobs.get(1)
    assert (job.n_done, job.n_infeasible) == (2, 1)
    assert store.fixed_points.get(1).cycle_mcot == 0.61
    rows = store.samples.page(job_id=1)
    assert [r.step_mcot for r in rows] == [0.7, None] and (rows[0].fixed_xdot, rows[0].fixed_y) == (3.5, 1.3)
    p = store.policies.get(1, with_checkpoint=True)
    assert (p.train_job_id, p.trained_on, p.checkpoint) == (2, [1], b"\x00\x01")
    assert store.plans.get(1).policy_id == 1
    with engine.connect() as c:
        centre = c.execute(text("SELECT ic_index, v_k, mcot, status FROM optimisation_table WHERE level = 0")).all()
        failed = c.execute(text("SELECT ic_index, status FROM optimisation_table WHERE NOT feasible")).all()
    assert [tuple(r) for r in centre] == [(0, 0.0, 0.7, "solved")] and [tuple(r) for r in failed] == [(1, "infeasible")]

    downgrade(engine, "0002")
    assert current_revision(engine) == "0002"
    assert "n_failed" in _columns(engine, "jobs") and "trained_on" not in _columns(engine, "policies")
    with engine.connect() as c:
        assert c.execute(text("SELECT mcot FROM optimisation_table ORDER BY mcot")).scalars().all() in ([None, 0.7],
                                                                                                          [0.7, None])
        assert c.execute(text("SELECT job_id FROM policies")).scalar() == 2
        assert c.execute(text("SELECT policy_id FROM plans")).scalar() == 1  # not nulled by the way down
    store.close()


def test_0004_fills_the_plan_log_columns_from_each_request_and_goes_back(db_url):
    import json

    store = Store(db_url)
    engine = store.engine
    upgrade(engine, "0003")
    request = {"start": [2.0, 1.3], "goal": [5.0, 1.3], "planner": "rrt-robust", "seed": 4}
    with engine.begin() as c:
        c.execute(text("INSERT INTO plans (id, created_at, policy_id, found, status, n_steps, request, result) "
                       "VALUES (1, :t, NULL, :f, 'found', 3, :r, '{}')"),
                  {"t": "2026-12-14 10:00:00", "f": True, "r": json.dumps(request)})
    assert store.migrate() == "0017"
    p = store.plans.get(1)
    assert (p.start, p.goal, p.planner, p.anonymous) == ((2.0, 1.3), (5.0, 1.3), "rrt-robust", True)
    assert p.request == request and store.plans.list()[0].request is None  # a listing reads no JSON
    downgrade(engine, "0003")
    assert "anonymous" not in _columns(engine, "plans") and "start_xdot" not in _columns(engine, "plans")
    with engine.connect() as c:
        stored = c.execute(text("SELECT request FROM plans")).scalar()
        assert (json.loads(stored) if isinstance(stored, str) else stored) == request  # text in SQLite, JSON in Postgres
    store.close()


def test_0006_and_0007_keep_a_0005_job_and_add_provenance_and_benchmarks_then_go_back(db_url):
    store = Store(db_url)
    engine = store.engine
    upgrade(engine, "0005")
    with engine.begin() as c:
        c.execute(text("INSERT INTO jobs (kind, status, parameters, n_total, n_done, n_infeasible, created_at, "
                       "updated_at) VALUES ('optimise', 'completed', '{}', 2, 2, 0, :t, :t)"),
                  {"t": "2026-12-15 10:00:00"})
        old = c.execute(text("SELECT id FROM jobs")).scalar()
    assert store.migrate() == "0017"
    assert store.jobs.get(old).provenance is None  # a job from before 0006: nothing recorded, nothing made up
    j = store.jobs.create(kind="optimise", parameters={}, provenance={"version": "9.9", "host": "h"})
    assert store.jobs.get(j.id).provenance == {"version": "9.9", "host": "h"}
    bid = store.benchmarks.add(parameters={"seeds": 1}, policy_id=None, runs=[
        dict(plan_id=None, planner="rrt", scenario="s", seed=0, status="no_path", found=False, n_steps=0,
             elapsed_ms=1.5, tree_size=10)])
    assert [(r.planner, r.found, r.tree_size) for r in store.benchmarks.runs(bid)] == [("rrt", False, 10)]
    downgrade(engine, "0005")
    assert "provenance" not in _columns(engine, "jobs")
    assert not {"benchmarks", "benchmark_runs"} & set(inspect(engine).get_table_names())
    with engine.connect() as c:
        assert c.execute(text("SELECT count(*) FROM jobs")).scalar() == 2
    store.close()
