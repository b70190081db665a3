"""The main job end to end through Ray into SQLite and Postgres: rows, counters, resume, kill, Ctrl-C."""

import os
import signal
import subprocess
import sys

import pytest
from sqlalchemy import text

from db.records import JobKind, JobStatus
from db.store import Store
from service.cli.jobs import INTERRUPT_EXIT_SECONDS
from tests.helpers import LONG_JOB, ChunkHold, Threads, assert_store_checks, wait_until
from workers.fanout import JobCancelled, JobFailed, run_optimise_job
from workers.jobspec import OptimiseJobSpec

SMALL = dict(fixed_points=[(3.0, 1.5), (4.0, 1.4)], sampler={"kind": "grid", "levels": 2, "angles": 5}, chunk_size=3)


def _job(store, **over):
    spec = OptimiseJobSpec(**{**SMALL, **over})
    return store.jobs.create(kind=JobKind.OPTIMISE, parameters=spec.as_dict(), n_total=spec.n_total).id, spec


def test_small_job_end_to_end(store, ray_cluster):
    job_id, spec = _job(store)
    seen = []
    summary = run_optimise_job(store, job_id, on_progress=lambda p: seen.append(p.n_done))
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.COMPLETED and job.n_total == job.n_done == 20 and job.n_infeasible == 0
    assert seen[-1] == 20 and seen == sorted(seen)
    rows = store.samples.page(job_id=job_id, limit=10_000)
    assert len(rows) == 20 and all(r.feasible for r in rows)
    assert all(r.worker and r.worker.count("/") == 2 for r in rows)  # host/node/pid of the Ray worker
    assert {(r.fixed_point_id, r.ic_index) for r in rows} == {(f, i) for f in {r.fixed_point_id for r in rows}
                                                             for i in range(10)}
    assert [s.n for s in summary.fixed_points] == [10, 10]
    # level-0 rows are the limit cycle's control
    for r in rows:
        if r.level == 0.0:
            assert r.status == "fixed_point" and r.p_c == 0.0 and r.p_r == 0.0


def test_resume_computes_only_missing_rows(store, ray_cluster):
    job_id, _ = _job(store)
    run_optimise_job(store, job_id)
    before = {(r.fixed_point_id, r.ic_index): (r.id, r.created_at) for r in store.samples.page(job_id=job_id)}
    # lose a few rows, as a killed driver would (plain SQL, as a user with sqlite3/psql would)
    with store.engine.begin() as c:
        c.execute(text("DELETE FROM samples WHERE job_id = :j AND ic_index >= 7"), {"j": job_id})
    store.jobs.update(job_id, status=JobStatus.CANCELLED)
    with pytest.raises(JobCancelled, match="is cancelled: it was not started"):
        run_optimise_job(store, job_id)  # a driver never starts a cancelled job
    assert store.jobs.transition(job_id, from_status=[JobStatus.CANCELLED], to_status=JobStatus.QUEUED)  # resumed
    run_optimise_job(store, job_id)
    after = {(r.fixed_point_id, r.ic_index): (r.id, r.created_at) for r in store.samples.page(job_id=job_id)}
    assert len(after) == 20 and store.jobs.get(job_id).status == JobStatus.COMPLETED
    kept = [k for k in before if k[1] < 7]
    assert all(after[k] == before[k] for k in kept)  # untouched: not recomputed
    assert all(after[k] != before[k] for k in before if k[1] >= 7)


def test_a_fixed_point_without_limit_cycle_fails_the_job(store, ray_cluster):
    job_id, _ = _job(store, fixed_points=[(3.0, 1.5), (-1.0, 1.5)])
    with pytest.raises(JobFailed, match="no limit cycle"):
        run_optimise_job(store, job_id)
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.FAILED and "no limit cycle" in job.error


def test_spec_validation():
    with pytest.raises(ValueError, match="at least one fixed point"):
        OptimiseJobSpec(fixed_points=[])
    with pytest.raises(ValueError, match="unknown sampler"):
        OptimiseJobSpec(fixed_points=[(2, 1.3)], sampler={"kind": "sobol"})
    with pytest.raises(ValueError, match="alpha"):
        OptimiseJobSpec(fixed_points=[(2, 1.3)], settings={"lyapunov": {"alpha": 2.0}})


def test_random_sampler_is_reproducible_on_resume():
    spec = OptimiseJobSpec(fixed_points=[(3.0, 1.5), (4.0, 1.4)], sampler={"kind": "random", "n": 7, "seed": 3})
    again = OptimiseJobSpec.from_dict(spec.as_dict())
    a, b = spec.initial_conditions((4.0, 1.4)), again.initial_conditions((4.0, 1.4))
    assert (a.states == b.states).all() and len(a) == 7
    assert not (spec.initial_conditions((3.0, 1.5)).states == a.states).all()


def _hopper(*args):
    exe = os.path.join(os.path.dirname(sys.executable), "hopper")
    return subprocess.Popen([exe, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _rows(url, job_id) -> int:
    s = Store(url)
    try:
        return s.samples.count(job_id=job_id)
    finally:
        s.close()


BIG = LONG_JOB
#: Its chunks wait while a test holds them (tests.helpers.ChunkHold): the job cannot complete before
#: the test has interrupted it, on any machine.
HELD = LONG_JOB["fixed_points"][-1]


def _driver_under_way(store, db_url, ray_cluster, rows: int):
    """A long job resumed by a `hopper optimise` process, once it has stored `rows` rows."""
    job_id, spec = _job(store, **BIG)
    proc = _hopper("optimise", "--resume", str(job_id), "--db", db_url, "--ray-address", ray_cluster)

    def stored():
        assert proc.poll() is None, proc.communicate()[1][-2000:]  # a driver that died says why
        return _rows(db_url, job_id) >= rows

    wait_until(stored, f"{rows} rows of job {job_id}", timeout=180, every=0.2)
    return job_id, spec, proc


@pytest.mark.slow
def test_killed_driver_loses_only_what_was_in_flight(store, db_url, ray_cluster):
    with ChunkHold(HELD):
        job_id, spec, proc = _driver_under_way(store, db_url, ray_cluster, 20)
        proc.kill()  # SIGKILL: no chance to clean up
        proc.wait(timeout=30)
        stored = {(r.fixed_point_id, r.ic_index): r.id for r in store.samples.page(job_id=job_id, limit=10_000)}
    assert 20 <= len(stored) < spec.n_total
    assert store.jobs.get(job_id).status == JobStatus.RUNNING  # as it was when killed
    run_optimise_job(store, job_id)
    after = {(r.fixed_point_id, r.ic_index): r.id for r in store.samples.page(job_id=job_id, limit=10_000)}
    assert len(after) == spec.n_total == store.samples.count(job_id=job_id)  # no duplicates, nothing missing
    assert all(after[k] == v for k, v in stored.items())  # stored rows were not recomputed
    assert store.jobs.get(job_id).status == JobStatus.COMPLETED
    assert_store_checks(store)


@pytest.mark.slow
def test_ctrl_c_cancels_and_keeps_rows(store, db_url, ray_cluster):
    with ChunkHold(HELD):
        job_id, spec, proc = _driver_under_way(store, db_url, ray_cluster, 10)
        proc.send_signal(signal.SIGINT)
        # the driver's own bound on its clean-up (then it exits anyway, printing its stacks), and a margin
        _, err = proc.communicate(timeout=INTERRUPT_EXIT_SECONDS + 30)
    assert proc.returncode == 130 and "clean-up took over" not in err, err
    assert f"hopper optimise --resume {job_id}" in err
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.CANCELLED and "interrupted" in job.error
    n = store.samples.count(job_id=job_id)
    assert 10 <= n < spec.n_total and job.n_done == n
    assert_store_checks(store)


HANGING_CLEAN_UP = """
import os, signal, sys, time
from service.cli.jobs import bounded_interrupt
with bounded_interrupt(7, seconds=1.0):
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(30)
    except KeyboardInterrupt:
        print("cleaning up", file=sys.stderr, flush=True)
        if sys.argv[1] == "twice":
            os.kill(os.getpid(), signal.SIGINT)
        time.sleep(120)  # a clean-up that never ends
"""


@pytest.mark.parametrize("how", ["once", "twice"])
def test_a_ctrl_c_whose_clean_up_hangs_still_exits(how):
    # once: the bound (1 s here) ends it and says where it hung; twice: the second Ctrl-C ends it at once
    proc = subprocess.run([sys.executable, "-c", HANGING_CLEAN_UP, how], capture_output=True, text=True,
                          timeout=60, cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert proc.returncode == 130 and "cleaning up" in proc.stderr, proc.stderr
    if how == "once":
        assert "job 7's clean-up took over 1 s" in proc.stderr and "most recent call first" in proc.stderr
    else:
        assert "interrupted twice: exiting now" in proc.stderr and "took over" not in proc.stderr


def _own_pids_with_title(fragment: str) -> list[int]:
    """This test process's descendants (its Ray cluster's raylet and workers) whose title (Ray sets
    ray::<task name> while a task runs) contains fragment: never another process of the machine."""
    parent, title = {}, {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    title[int(d)] = f.read()
                with open(f"/proc/{d}/stat") as f:
                    parent[int(d)] = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    mine, grew = {os.getpid()}, True
    while grew:
        new = {p for p, pp in parent.items() if pp in mine} - mine
        mine |= new
        grew = bool(new)
    return [p for p in mine if fragment.encode() in title.get(p, b"") and p != os.getpid()]


@pytest.mark.slow
def test_a_crashed_worker_is_retried_by_ray(store, ray_cluster):
    job_id, spec = _job(store, **BIG)
    killed = []
    with ChunkHold(HELD) as hold:
        def kill_one_worker():
            # a held chunk's worker: it is mid-task until released, so the kill lands in a task
            pid = wait_until(lambda: next(iter(_own_pids_with_title("ray::solve_chunk")), None),
                             "a solve_chunk task of this session's cluster", timeout=180, every=0.02)
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
            hold.release()

        killer = Threads(kill_one_worker, 1)
        run_optimise_job(store, job_id)
        killer.join()
    assert killed
    assert store.samples.count(job_id=job_id) == spec.n_total  # the lost chunk was computed again
    assert store.jobs.get(job_id).status == JobStatus.COMPLETED
    assert_store_checks(store)


@pytest.mark.slow
def test_hopper_jobs_cancel_stops_a_driver_in_another_process(store, db_url, ray_cluster):
    with ChunkHold(HELD):
        job_id, spec, proc = _driver_under_way(store, db_url, ray_cluster, 20)
        cancel = subprocess.run([os.path.join(os.path.dirname(sys.executable), "hopper"), "jobs", "cancel",
                                 str(job_id), "--db", db_url], capture_output=True, text=True, timeout=60)
        assert cancel.returncode == 0 and "cancelled" in cancel.stdout, cancel.stderr
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 1 and f"job {job_id} was cancelled; its rows are kept" in err
    job = store.jobs.get(job_id)
    n = store.samples.count(job_id=job_id)
    assert job.status == JobStatus.CANCELLED and 20 <= n < spec.n_total and job.n_done == n
    assert_store_checks(store)
    assert store.jobs.transition(job_id, from_status=[JobStatus.CANCELLED], to_status=JobStatus.QUEUED)  # resumed
    run_optimise_job(store, job_id)  # and finished
    assert store.samples.count(job_id=job_id) == spec.n_total


def test_a_cancel_between_the_claim_and_the_drivers_start_stands(store, ray_cluster):
    job_id, _ = _job(store)
    assert store.jobs.claim(job_id, "a runner")  # the runner claimed it ...
    store.jobs.transition(job_id, from_status=[JobStatus.RUNNING], to_status=JobStatus.CANCELLED)  # ... a cancel
    with pytest.raises(JobCancelled):
        run_optimise_job(store, job_id)  # ... then its driver starts: it must not overwrite the cancel
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.CANCELLED and store.samples.count(job_id=job_id) == 0


def test_a_cancel_after_the_last_result_stands(store, ray_cluster, monkeypatch):
    job_id, spec = _job(store)
    real = store.jobs.refresh_counts
    full = []

    def counts_then_cancel(jid):
        out = real(jid)
        if out[0] == spec.n_total:
            full.append(1)
            if len(full) == 1:  # the driver's final count, after its loop saw the job still running
                store.jobs.transition(jid, from_status=[JobStatus.RUNNING], to_status=JobStatus.CANCELLED)
        return out

    monkeypatch.setattr(store.jobs, "refresh_counts", counts_then_cancel)
    with pytest.raises(JobCancelled, match="cancelled after its last result"):
        run_optimise_job(store, job_id)
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.CANCELLED and job.n_done == spec.n_total and job.result is None


def test_the_driver_counts_rows_as_they_come_and_recounts_only_at_start_and_end(store, ray_cluster, monkeypatch):
    job_id, spec = _job(store)
    real, recounts, progress = store.jobs.refresh_counts, [], []
    monkeypatch.setattr(store.jobs, "refresh_counts", lambda jid: recounts.append(1) or real(jid))
    outcome = run_optimise_job(store, job_id, max_in_flight=1, poll_seconds=0.0,
                               on_progress=lambda p: progress.append(p.n_done))
    # a COUNT over the job's rows per chunk grew with the table; the running count is what the rows say
    assert len(recounts) == 2 and outcome.n_done == spec.n_total == store.samples.count(job_id=job_id)
    assert progress[0] == 0 and progress[-1] == spec.n_total and progress == sorted(progress) and len(progress) > 2
