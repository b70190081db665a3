"""An execute job's execution is keyed by the job's id (executions.job_id, unique: migration 0010), on both
stores: stored twice for one job (a driver run again after its insert) it is one row; the database itself
refuses a second; executions stored by execute jobs before 0010 are keyed from their job's result."""

import pytest
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError

from db.records import JobKind, JobStatus
from db.session import downgrade as _downgrade
from db.session import upgrade
from db.store import Store
from tests.db.test_migrations import _columns

ROW = dict(policy_id=None, controller="feedback", n_trials=1, success_rate=1.0, parameters={}, summary={},
           trials=[{"index": 0}])


def _plan(store: Store) -> int:
    return store.plans.add(request={}, result={"found": True}, policy_id=None)


def _executions(store: Store, plan_id: int) -> list[tuple]:
    with store.engine.connect() as c:
        return [tuple(r) for r in c.execute(text("SELECT id, job_id FROM executions WHERE plan_id = :p ORDER BY id"),
                                            {"p": plan_id})]


def test_a_job_stored_twice_is_one_execution_whatever_its_result_says(store):
    plan_id = _plan(store)
    job = store.jobs.create(kind=JobKind.EXECUTE, parameters={}, n_total=1, status=JobStatus.RUNNING)
    eid, completed = store.executions.add_for_job(job.id, n_done=1, plan_id=plan_id, **ROW)
    assert completed and store.jobs.require(job.id).result == {"execution_id": eid}
    assert store.executions.get(eid).job_id == job.id
    # its driver run again after the insert (a retried Ray task, a take-over), the job handed back
    # running with its result gone: the key is the execution's own job_id, not the job's result
    assert store.jobs.transition(job.id, from_status=[JobStatus.COMPLETED], to_status=JobStatus.RUNNING, result=None)
    again, completed = store.executions.add_for_job(job.id, n_done=1, plan_id=plan_id, **ROW)
    assert (again, completed) == (eid, True) and _executions(store, plan_id) == [(eid, job.id)]
    assert store.jobs.require(job.id).result == {"execution_id": eid}
    # executions run in a request have no job: any number of them
    store.executions.add(plan_id=plan_id, **ROW)
    store.executions.add(plan_id=plan_id, **ROW)
    assert [j for _, j in _executions(store, plan_id)] == [job.id, None, None]


def test_the_database_refuses_a_second_execution_of_one_job(store):
    plan_id = _plan(store)
    job = store.jobs.create(kind=JobKind.EXECUTE, parameters={}, n_total=1)
    insert = text("INSERT INTO executions (created_at, plan_id, controller, n_trials, success_rate, parameters, "
                  "summary, trials, job_id) VALUES (:t, :p, 'feedback', 1, 1.0, '{}', '{}', '[]', :j)")
    values = {"t": "2026-12-17 10:00:00", "p": plan_id, "j": job.id}
    with store.engine.begin() as c:
        c.execute(insert, values)
    with pytest.raises(IntegrityError):
        with store.engine.begin() as c:
            c.execute(insert, values)
    # a deleted job leaves its execution, no longer keyed
    assert store.jobs.delete(job.id, statuses=list(JobStatus)) == 0
    assert [j for _, j in _executions(store, plan_id)] == [None]


def test_0010_keys_the_executions_of_old_execute_jobs_and_goes_back(db_url):
    store = Store(db_url)
    engine = store.engine
    upgrade(engine, "0009")
    with engine.begin() as c:
        c.execute(text("INSERT INTO plans (id, created_at, found, status, n_steps, request, result) "
                       "VALUES (1, :t, :f, 'found', 3, '{}', '{}')"), {"t": "2026-12-16 10:00:00", "f": True})
        for eid in (1, 2):  # 1 stored by job 1 under 0009; 2 run in a request
            c.execute(text("INSERT INTO executions (id, created_at, plan_id, controller, n_trials, success_rate, "
                           "parameters, summary, trials) VALUES (:e, :t, 1, 'feedback', 1, 1.0, '{}', '{}', '[]')"),
                      {"e": eid, "t": "2026-12-16 10:00:00"})
        c.execute(text("INSERT INTO jobs (id, kind, status, parameters, n_total, n_done, n_infeasible, result, "
                       "created_at, updated_at) VALUES (1, 'execute', 'completed', '{}', 1, 1, 0, :r, :t, :t), "
                       "(2, 'execute', 'cancelled', '{}', 1, 0, 0, NULL, :t, :t)"),
                  {"r": '{"execution_id": 1}', "t": "2026-12-16 10:00:00"})
    assert store.migrate() == "0017"
    assert _executions(store, 1) == [(1, 1), (2, None)]
    assert store.executions.get(1).job_id == 1 and store.jobs.require(1).result == {"execution_id": 1}
    # the old job's driver run again stores nothing: its execution is found by its key
    assert store.jobs.transition(1, from_status=[JobStatus.COMPLETED], to_status=JobStatus.RUNNING)
    assert store.executions.add_for_job(1, n_done=1, plan_id=1, **ROW) == (1, True)
    assert len(_executions(store, 1)) == 2
    _downgrade(engine, "0009")
    assert "job_id" not in _columns(engine, "executions")
    with engine.connect() as c:
        assert c.execute(text("SELECT count(*) FROM executions")).scalar() == 2
    store.close()
