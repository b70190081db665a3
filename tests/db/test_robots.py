"""Robots in the store (issue 31, migration 0012), against SQLite and Postgres: the paper's hopper is
robot 1 and owns every row stored before; a robot round-trips as Robot.from_dict's spec; a taken name
and a used robot are refused without writing anything; rows of two robots never mix."""

import json

import pytest
from sqlalchemy import inspect, text
from sqlalchemy.exc import IntegrityError

from db import PAPER_ROBOT_ID
from db.errors import AlreadyExists, InUse, StoreError
from db.records import JobKind
from db.session import current_revision, downgrade, upgrade
from db.store import Store
from workers.model.robot import PAPER, SMALL, Robot

OWNED = ("jobs", "fixed_points", "policies", "plans", "executions", "benchmarks", "funnels")
T = "2026-12-17 10:00:00"
FUNNEL = dict(controller="policy", fixed_xdot=3.0, fixed_y=1.5, c=0.5, c_star=0.25, n=10, n_within=8, n_met_within=8,
              lower_bound=0.7, share_met=0.8, share_strict=0.6, v_floor=1e-6, seed=0, alpha=0.05, confidence=0.95,
              target=0.9, method="fast", failures=[])


def _rows_under_0011(engine) -> None:
    """One row in each table that 0012 gives a robot, as the 0011 code wrote them (ids 1, 2 of a fresh store)."""
    with engine.begin() as c:
        c.execute(text("INSERT INTO jobs (kind, status, parameters, n_total, n_done, n_infeasible, created_at, "
                       "updated_at) VALUES ('optimise', 'completed', '{}', 1, 1, 0, :t, :t), "
                       "('train', 'completed', '{}', 0, 0, 0, :t, :t)"), {"t": T})
        c.execute(text("INSERT INTO fixed_points (xdot, y, theta_star, cycle_mcot, params_key, params, "
                       "created_at) VALUES (3.0, 1.5, 0.227, 0.67, 'k', '{}', :t)"), {"t": T})
        c.execute(text("INSERT INTO samples (job_id, fixed_point_id, ic_index, xdot, y, theta, p_c, p_r, v_k, "
                       "feasible, status, message, nit, nfev, solve_time, created_at) "
                       "VALUES (1, 1, 0, 3.0, 1.5, 0.2, 0, 10, 0.1, :f, 'solved', 'm', 1, 1, 0.1, :t)"),
                  {"f": True, "t": T})
        c.execute(text("INSERT INTO policies (created_at, train_job_id, sha256, n_rows, meta, checkpoint, valid) "
                       "VALUES (:t, 2, 'abc', 1, '{}', :blob, :v)"), {"t": T, "blob": b"\x00", "v": True})
        c.execute(text("INSERT INTO plans (created_at, policy_id, found, status, n_steps, request, result) "
                       "VALUES (:t, 1, :f, 'found', 3, '{}', '{}')"), {"t": T, "f": True})
        c.execute(text("INSERT INTO executions (created_at, plan_id, policy_id, controller, n_trials, "
                       "success_rate, parameters, summary, trials) VALUES (:t, 1, 1, 'feedback', 1, 1.0, '{}', "
                       "'{}', '[]')"), {"t": T})
        c.execute(text("INSERT INTO benchmarks (created_at, policy_id, parameters, n_runs) "
                       "VALUES (:t, 1, '{}', 0)"), {"t": T})
        c.execute(text(f"INSERT INTO funnels (created_at, policy_id, job_id, {', '.join(FUNNEL)}) VALUES (:t, 1, NULL, "
                       f"{', '.join(':' + k for k in FUNNEL)})"), {"t": T, **FUNNEL, "failures": "[]"})


def test_0012_gives_every_stored_row_the_paper_robot_and_goes_back(db_url):
    store = Store(db_url)
    engine = store.engine
    upgrade(engine, "0011")
    _rows_under_0011(engine)
    assert store.migrate() == "0017"

    assert [r.name for r in store.robots.list()] == ["paper"] and store.robots.get("paper").id == PAPER_ROBOT_ID
    with engine.connect() as c:
        for table in OWNED:
            assert set(c.execute(text(f"SELECT robot_id FROM {table}")).scalars()) == {1}, table
    assert store.robots.usage(PAPER_ROBOT_ID) == {t: (2 if t == "jobs" else 1) for t in OWNED}
    assert store.jobs.get(1).robot_id == 1 and store.policies.get(None).robot_id == 1
    assert store.samples.count(job_id=1) == 1 and store.plans.get(1).policy_id == 1  # nothing cascaded away
    insp = inspect(engine)
    for table in OWNED:  # the column is the models': not null, a foreign key to robots, indexed
        col = next(c for c in insp.get_columns(table) if c["name"] == "robot_id")
        assert col["nullable"] is False, table
        assert any(fk["constrained_columns"] == ["robot_id"] and fk["referred_table"] == "robots"
                   for fk in insp.get_foreign_keys(table)), table
        assert any(ix["column_names"] == ["robot_id"] for ix in insp.get_indexes(table)), table
    with engine.connect() as c:  # the view survived the rebuild of fixed_points
        assert c.execute(text("SELECT fixed_xdot, job_id FROM optimisation_table")).one() == (3.0, 1)
    # a fixed point at the same state for another robot is a row of its own (the key includes the robot)
    small = store.robots.add(SMALL.as_dict()).id
    assert small == 2  # Postgres' sequence was moved past the paper's id 1

    fp = store.fixed_points.upsert(xdot=3.0, y=1.5, theta_star=0.2, cycle_mcot=0.6, params={}, robot_id=small)
    assert fp != 1
    with pytest.raises(RuntimeError, match="hold rows of robots other than paper"):
        downgrade(engine, "0011")  # 0011 has no robots: the row would silently become the paper's
    assert current_revision(engine) == "0017"
    with engine.begin() as c:
        c.execute(text("DELETE FROM fixed_points WHERE id = :i"), {"i": fp})

    downgrade(engine, "0011")
    assert current_revision(engine) == "0011" and "robots" not in inspect(engine).get_table_names()
    assert all("robot_id" not in {c["name"] for c in inspect(engine).get_columns(t)} for t in OWNED)
    with engine.connect() as c:
        assert c.execute(text("SELECT count(*) FROM samples")).scalar() == 1
        assert c.execute(text("SELECT policy_id FROM plans")).scalar() == 1  # not nulled by the way down
        assert c.execute(text("SELECT plan_id FROM executions")).scalar() == 1
        assert c.execute(text("SELECT count(*) FROM optimisation_table")).scalar() == 1
    store.close()


def test_the_foreign_keys_hold_after_migrating(store):
    # db.session turns SQLite's foreign keys off while migrating: they must be on again for the store's work
    with pytest.raises(IntegrityError):
        with store.engine.begin() as c:
            c.execute(text("INSERT INTO benchmarks (created_at, policy_id, parameters, n_runs, robot_id) "
                           "VALUES (:t, NULL, '{}', 0, 99)"), {"t": T})
    with pytest.raises(IntegrityError):
        store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, robot_id=99)
    assert store.jobs.count() == 0


def test_the_paper_row_is_the_paper_robot(store):
    paper = store.robots.get("paper")
    assert paper.spec == PAPER.as_dict()  # every number, and the description, as workers' PAPER has them
    assert Robot.from_dict(paper.spec) == PAPER
    assert store.robots.get_id(PAPER_ROBOT_ID) == paper and paper.created_at.tzinfo is not None


def test_a_robot_round_trips_as_its_spec(store):
    added = store.robots.add(SMALL.as_dict())
    assert added.name == "small" and added.spec == SMALL.as_dict()
    assert store.robots.get("small") == added and store.robots.get_id(added.id) == added
    assert Robot.from_dict(store.robots.get("small").spec) == SMALL
    assert [r.name for r in store.robots.list()] == ["paper", "small"]
    assert store.robots.get("nobody") is None and store.robots.get_id(2**40) is None


def test_a_taken_name_is_refused_and_nothing_is_written(store):
    store.robots.add(SMALL.as_dict())
    other = {**SMALL.as_dict(), "p_c_max": 1.0}
    with pytest.raises(AlreadyExists, match="robot 'small' exists already"):
        store.robots.add(other)
    with pytest.raises(AlreadyExists, match="robot 'paper' exists already"):
        store.robots.add(PAPER.as_dict())
    assert [r.name for r in store.robots.list()] == ["paper", "small"]
    assert store.robots.get("small").spec == SMALL.as_dict()  # the first one's numbers stand
    # a spec of the wrong shape stores nothing either
    broken = SMALL.as_dict() | {"name": "broken"}
    del broken["s2"]
    with pytest.raises(KeyError):
        store.robots.add(broken)
    with pytest.raises(ValueError, match="p_r_max must be a number"):
        store.robots.add(SMALL.as_dict() | {"name": "broken", "p_r_max": "lots"})
    with pytest.raises(ValueError, match="1 to 40 characters"):
        store.robots.add(SMALL.as_dict() | {"name": "x" * 41})
    assert len(store.robots.list()) == 2


def _robot_rows(store, robot_id: int, tag: str) -> dict:
    """A job, policy, plan, execution, fixed point, benchmark and funnel of one robot."""
    job = store.jobs.create(kind=JobKind.OPTIMISE, parameters={"tag": tag}, robot_id=robot_id).id
    fp = store.fixed_points.upsert(xdot=3.0, y=1.5, theta_star=0.227, cycle_mcot=0.67, params={"m": 80.0},
                                   robot_id=robot_id)
    store.samples.upsert(job_id=job, fixed_point_id=fp, rows=[dict(
        ic_index=i, level=0.0, angle_index=0, xdot=3.0, y=1.5, theta=0.2, p_c=0.0, p_r=0.0, next_xdot=3.0,
        next_y=1.5, v_k=0.0, v_next=0.0, step_mcot=0.6, feasible=True, status="solved", message="m", nit=1, nfev=1,
        solve_time=0.1, worker=None) for i in range(3 if tag == "paper" else 2)])
    policy = store.policies.add(checkpoint=b"\x00", sha256=tag, meta={}, n_rows=1, trained_on=[job],
                                robot_id=robot_id)
    plan = store.plans.add(request={"tag": tag}, result={"found": True, "status": "found", "n_steps": 1},
                           policy_id=policy, robot_id=robot_id)
    execution = store.executions.add(plan_id=plan, policy_id=policy, controller="feedback", n_trials=1,
                                     success_rate=1.0, parameters={}, summary={}, trials=[])
    benchmark = store.benchmarks.add(parameters={"tag": tag}, policy_id=policy, runs=[], robot_id=robot_id)
    store.funnels.upsert(policy_id=policy, job_id=None, result=FUNNEL)
    return dict(job=job, fixed_point=fp, policy=policy, plan=plan, execution=execution, benchmark=benchmark)


def test_rows_of_two_robots_never_mix(store):
    small = store.robots.add(SMALL.as_dict()).id
    mine = {PAPER_ROBOT_ID: _robot_rows(store, PAPER_ROBOT_ID, "paper"), small: _robot_rows(store, small, "small")}
    assert mine[1]["fixed_point"] != mine[small]["fixed_point"]  # same state, same params: each robot's own row
    for rid, ids in mine.items():
        assert [j.id for j in store.jobs.list(robot_id=rid)] == [ids["job"]]
        assert [j.robot_id for j in store.jobs.list(robot_id=rid, kind=JobKind.OPTIMISE)] == [rid]
        assert [p.id for p in store.policies.list(robot_id=rid)] == [ids["policy"]]
        assert [p.id for p in store.plans.list(robot_id=rid)] == [ids["plan"]]
        assert [e.id for e in store.executions.list(robot_id=rid)] == [ids["execution"]]
        assert [f.id for f in store.fixed_points.list(robot_id=rid)] == [ids["fixed_point"]]
        assert {r.job_id for r in store.samples.page(robot_id=rid)} == {ids["job"]}
        assert store.samples.count(robot_id=rid) == (3 if rid == PAPER_ROBOT_ID else 2)
        assert {r.job_id for r in store.samples.export(robot_id=rid, fixed_xdot=3.0)} == {ids["job"]}
        assert [b.id for b in store.benchmarks.list(robot_id=rid)] == [ids["benchmark"]]
        assert store.executions.get(ids["execution"]).robot_id == rid  # the plan's robot
        assert [f.robot_id for f in store.funnels.list(ids["policy"])] == [rid]  # the policy's robot
        for repo in (store.jobs, store.policies, store.plans, store.executions, store.fixed_points, store.benchmarks):
            assert repo.count(robot_id=rid) == 1
        assert store.funnels.count(robot_id=rid) == 1 and store.plans.by_status(robot_id=rid) == {"found": 1}
        assert store.robots.usage(rid) == {t: 1 for t in OWNED}
    assert store.jobs.count() == store.plans.count() == store.fixed_points.count() == 2  # no filter: both
    assert store.robots.mixed() == []
    # a row pointing at another robot's is refused, not stored
    with pytest.raises(StoreError, match=f"plan {mine[1]['plan']} is robot 1's, not robot {small}'s"):
        store.executions.add(plan_id=mine[1]["plan"], policy_id=None, controller="feedback", n_trials=1,
                             success_rate=1.0, parameters={}, summary={}, trials=[], robot_id=small)
    with pytest.raises(StoreError, match=f"policy {mine[small]['policy']} is robot {small}'s, not robot 1's"):
        store.funnels.upsert(policy_id=mine[small]["policy"], job_id=None, result=FUNNEL, robot_id=1)
    assert store.executions.count() == 2 and store.funnels.count() == 2


def test_an_execute_job_stores_its_execution_as_its_plans_robot(store):
    small = store.robots.add(SMALL.as_dict()).id
    plan = store.plans.add(request={}, result={"found": True, "status": "found"}, policy_id=None, robot_id=small)
    job = store.jobs.create(kind=JobKind.EXECUTE, parameters={}, robot_id=small).id
    assert store.jobs.claim(job)
    eid, completed = store.executions.add_for_job(job, n_done=1, plan_id=plan, policy_id=None, controller="feedback",
                                                  n_trials=1, success_rate=1.0, parameters={}, summary={}, trials=[])
    assert completed and store.executions.get(eid).robot_id == small
    paper_job = store.jobs.create(kind=JobKind.EXECUTE, parameters={}).id  # the paper's job, small's plan
    assert store.jobs.claim(paper_job)
    with pytest.raises(StoreError, match=f"plan {plan} is robot {small}'s, not robot 1's"):
        store.executions.add_for_job(paper_job, n_done=1, plan_id=plan, policy_id=None, controller="feedback",
                                     n_trials=1, success_rate=1.0, parameters={}, summary={}, trials=[])
    assert store.executions.count() == 1 and store.jobs.get(paper_job).result is None
    assert store.executions.list(robot_id=PAPER_ROBOT_ID) == []


def test_the_latest_policy_is_per_robot(store):
    small = store.robots.add(SMALL.as_dict()).id
    assert store.policies.latest(robot_id=small) is None and store.policies.latest_id(robot_id=small) is None
    p1 = store.policies.add(checkpoint=b"1", sha256="1", meta={}, n_rows=1, trained_on=[])
    p2 = store.policies.add(checkpoint=b"2", sha256="2", meta={}, n_rows=1, trained_on=[], robot_id=small)
    assert store.policies.latest_id() == p2 and store.policies.latest().id == p2  # no robot: the newest of all
    assert store.policies.latest_id(robot_id=PAPER_ROBOT_ID) == p1
    assert store.policies.latest(robot_id=PAPER_ROBOT_ID, with_checkpoint=True).checkpoint == b"1"
    assert store.policies.latest_id(robot_id=small) == p2 == store.policies.get(None, robot_id=small).id
    assert store.policies.get(p1, robot_id=small) is None  # another robot's policy is not this robot's
    assert store.policies.get(p1, robot_id=PAPER_ROBOT_ID).id == p1
    store.policies.mark_invalid(p2)
    assert store.policies.latest_id(robot_id=small) is None and store.policies.latest_id() == p1


def test_a_used_robot_cannot_be_changed_or_deleted(store):
    small = store.robots.add(SMALL.as_dict()).id
    ids = _robot_rows(store, small, "small")
    usage = {t: 1 for t in OWNED}
    assert store.robots.usage(small) == usage
    with pytest.raises(InUse, match=r"^robot 'small' is used by 1 job, 1 fixed point, 1 policy, 1 plan, 1 execution, "
                                    r"1 benchmark, 1 funnel: add a new robot instead$") as e:
        store.robots.delete("small")
    assert e.value.usage == usage
    with pytest.raises(InUse) as e:
        store.robots.replace("small", {**SMALL.as_dict(), "p_c_max": 1.0})
    assert e.value.usage == usage
    assert store.robots.get("small").spec == SMALL.as_dict()  # unchanged
    # once nothing uses it, it may change, and go
    store.jobs.create(kind=JobKind.TRAIN, parameters={}, robot_id=small)
    with pytest.raises(InUse, match="used by 2 jobs, 1 fixed point"):
        store.robots.delete("small")
    with store.engine.begin() as c:
        for table in ("executions", "funnels", "benchmarks", "plans", "policies", "jobs", "fixed_points"):
            c.execute(text(f"DELETE FROM {table} WHERE robot_id = :r"), {"r": small})
    assert store.robots.usage(small) == {} and store.samples.count(job_id=ids["job"]) == 0
    changed = store.robots.replace("small", {**SMALL.as_dict(), "name": "tiny", "p_c_max": 1.0})
    assert (changed.id, changed.name, changed.spec["p_c_max"]) == (small, "tiny", 1.0)
    with pytest.raises(AlreadyExists, match="robot 'paper' exists already"):
        store.robots.replace("tiny", PAPER.as_dict())
    assert store.robots.replace("nobody", SMALL.as_dict()) is None
    assert store.robots.delete("tiny") is True and store.robots.delete("tiny") is False
    assert [r.name for r in store.robots.list()] == ["paper"]
    with pytest.raises(InUse, match="robot 'paper' is used by 1 job"):  # rows of its own
        store.jobs.create(kind=JobKind.TRAIN, parameters={})
        store.robots.delete("paper")


def test_counts_per_robot_and_rows_that_mix_are_found(store):
    small = store.robots.add(SMALL.as_dict()).id
    _robot_rows(store, PAPER_ROBOT_ID, "paper")
    ids = _robot_rows(store, small, "small")
    counts = {c.name: c for c in store.robots.counts()}
    assert list(counts) == ["paper", "small"]
    assert (counts["paper"].jobs, counts["paper"].samples, counts["paper"].plans) == (1, 3, 1)
    assert (counts["small"].robot_id, counts["small"].jobs, counts["small"].samples) == (small, 1, 2)
    assert all(getattr(counts["small"], t) == 1 for t in OWNED)
    store.robots.add(SMALL.as_dict() | {"name": "unused"})
    assert [getattr(store.robots.counts()[2], t) for t in OWNED + ("samples",)] == [0] * 8
    # damage written behind the store's back: an execution moved to the paper, its plan still small's
    with store.engine.begin() as c:
        c.execute(text("UPDATE executions SET robot_id = 1 WHERE id = :e"), {"e": ids["execution"]})
        c.execute(text("UPDATE jobs SET robot_id = 1 WHERE id = :j"), {"j": ids["job"]})
    found = store.robots.mixed()
    assert f"execution {ids['execution']} (robot 1) of plan {ids['plan']} (robot {small})" in found
    assert f"job {ids['job']} (robot 1): 2 samples of fixed points of robot {small}" in found
    assert f"execution {ids['execution']} (robot 1) uses policy {ids['policy']} (robot {small})" in found
    assert len(found) == 3
    assert json.dumps([c.__dict__ for c in store.robots.counts()])  # plain numbers, for a report


def test_the_migrated_schema_is_the_models(store):
    # tables, columns, nullability, indexes, unique and foreign keys: what autogenerate would change (nothing)
    from alembic.autogenerate import compare_metadata
    from alembic.migration import MigrationContext

    from db.models import Base

    with store.engine.connect() as c:
        assert compare_metadata(MigrationContext.configure(c), Base.metadata) == []
