"""The job use cases, once, against SQLite and Postgres: the rules, the lifecycle, the reports."""

import pytest

from db.records import JobKind, JobStatus
from service.runner.drivers import run_job
from service.usecases import jobs
from service.usecases.errors import Conflict, InvalidRequest, NotFound


def _req(**kw):
    return jobs.OptimiseJobRequest(**{"fixed_points": [(3.0, 1.5)], "grid": (2, 3), **kw})


def test_submit_records_a_queued_job_with_its_spec(ctx):
    j = jobs.submit_optimise(ctx, _req(max_force=3000, theta_bounds=(0.0, 0.8), gradients="fd"))
    assert j.status == JobStatus.QUEUED and j.kind == JobKind.OPTIMISE and j.n_total == 6
    b = j.parameters["settings"]["bounds"]
    assert b["p_c"] == [0.0, 3000.0] and b["theta"] == [0.0, 0.8] and j.parameters["settings"]["gradients"] == "fd"
    assert jobs.submit_optimise(ctx, _req()).parameters["settings"]["bounds"]["theta"] == [-0.5, 1.0]
    assert jobs.submit_optimise(ctx, _req(), run_here=True).status == JobStatus.RUNNING
    # the solver: warm starts by default, today's cold starts when asked (bench/pipeline.py runs both)
    assert jobs.submit_optimise(ctx, _req()).parameters["settings"]["solver"] == "neighbour"
    assert jobs.submit_optimise(ctx, _req(solver="legacy")).parameters["settings"]["solver"] == "legacy"


@pytest.mark.parametrize("kw,message", [
    (dict(grid=(100_000, 100_000)), "10,000,000,000 optimisations .* the limit is 1,000,000 .HOPPER_MAX_JOB_SOLVES"),
    (dict(random=10**9), "1,000,000,000 optimisations"),
    (dict(fixed_points=[(3.0, 1.5), (-1.0, 1.5)]), "no limit cycle at xdot=-1"),
    (dict(fixed_points=[(3.0, 0.3)]), "the apex must lie above the touchdown height"),
    (dict(fixed_points=[(3.0, 0.5)]), r"no limit cycle through apex \(3, 0.5\)"),
])
def test_bad_jobs_are_refused_before_anything_is_stored(ctx, kw, message):
    with pytest.raises(InvalidRequest, match=message):
        jobs.submit_optimise(ctx, _req(**kw))
    assert ctx.store.jobs.count() == 0


@pytest.mark.parametrize("kw,message", [
    (dict(theta_bounds=(0.5, 0.1)), "theta_bounds: lo 0.5 > hi 0.1"),
    (dict(theta_bounds=(-2.0, 0.1)), "greater than -1.57"),
    (dict(max_force=-5.0), "greater than or equal to 0"),
    (dict(gradients="adjoint"), "'exact' or 'fd'"),
    (dict(solver="warm"), "'neighbour' or 'legacy'"),
])
def test_malformed_job_requests_are_refused_by_the_model(kw, message):
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match=message):
        _req(**kw)


def test_the_size_limit_is_a_setting(ctx):
    ctx.settings = ctx.settings.model_copy(update={"max_job_solves": 5})
    with pytest.raises(InvalidRequest, match="the limit is 5"):
        jobs.submit_optimise(ctx, _req())


def test_train_requests_are_checked(ctx, paper_job):
    with pytest.raises(NotFound, match="no optimisation job with id 99"):
        jobs.submit_train(ctx, jobs.TrainJobRequest(job_ids=[99]))
    j = jobs.submit_train(ctx, jobs.TrainJobRequest(job_ids=[paper_job], epochs=5))
    stored = ctx.store.jobs.get(j.id).parameters
    assert j.kind == JobKind.TRAIN and stored["checkpoint_dir"] == ctx.settings.checkpoint_dir  # both doors
    assert "checkpoint_dir" not in j.parameters  # a server path: stored, never shown
    # a job named many times is one table: stored once (the fuzzer's 1000 x [1] held a request past 10 s)
    j = jobs.submit_train(ctx, jobs.TrainJobRequest(job_ids=[paper_job] * 1000, epochs=5))
    assert ctx.store.jobs.get(j.id).parameters["job_ids"] == [paper_job]
    # the path its funnels job steps on: hybrid by default, all-reference (as before) when asked
    assert ctx.store.jobs.get(j.id).parameters["funnel_method"] == "hybrid"
    j = jobs.submit_train(ctx, jobs.TrainJobRequest(job_ids=[paper_job], funnel_method="reference"))
    assert ctx.store.jobs.get(j.id).parameters["funnel_method"] == "reference"
    with pytest.raises(ValueError, match="'hybrid' or 'reference'"):
        jobs.TrainJobRequest(job_ids=[paper_job], funnel_method="fast")  # the fast path alone verifies nothing


def test_cancel_resume_delete_lifecycle(ctx):
    j = jobs.submit_optimise(ctx, _req()).id
    assert jobs.cancel_job(ctx, j).status == JobStatus.CANCELLED
    assert jobs.cancel_job(ctx, j).status == JobStatus.CANCELLED  # idempotent
    assert jobs.prepare_resume(ctx, j, queue=True).status == JobStatus.QUEUED
    with pytest.raises(Conflict, match="queued: cancel it before deleting it"):
        jobs.delete_job(ctx, j)
    jobs.cancel_job(ctx, j)
    assert jobs.delete_job(ctx, j).job_id == j
    with pytest.raises(NotFound):
        jobs.job_report(ctx, j)
    done = ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, status=JobStatus.COMPLETED).id
    with pytest.raises(Conflict, match="completed: nothing to cancel"):
        jobs.cancel_job(ctx, done)
    with pytest.raises(Conflict, match="completed: nothing to resume"):
        jobs.prepare_resume(ctx, done, queue=True)
    running = ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, status=JobStatus.RUNNING).id
    with pytest.raises(Conflict, match="running: only cancelled or failed jobs can be resumed"):
        jobs.prepare_resume(ctx, running, queue=True)  # (POST /jobs/{id}/resume: 409)
    assert ctx.store.jobs.get(running).status == JobStatus.RUNNING


def test_resume_here_holds_the_job_at_once_and_refuses_one_whose_driver_beats(ctx):
    from datetime import datetime, timedelta, timezone

    from workers.jobs import driver_name

    # a cancelled job: held for this process in the same statement (its name, a fresh beat), so a runner
    # polling before its driver starts does not see a silent running job and drive it too
    j = jobs.submit_optimise(ctx, _req()).id
    jobs.cancel_job(ctx, j)
    held = jobs.prepare_resume(ctx, j, queue=False)
    rec = ctx.store.jobs.get(j)
    assert held.status == rec.status == JobStatus.RUNNING and rec.runner == driver_name()
    assert datetime.now(timezone.utc) - rec.heartbeat_at < timedelta(seconds=30)
    assert not ctx.store.jobs.take_over(j, "runner elsewhere", silent_for=ctx.settings.stale_job_seconds)
    # its driver beating (another runner's): refused with what to do, nothing changed
    ctx.store.jobs.heartbeat(j, "runner elsewhere")
    ctx.store.jobs.update(j, runner="runner elsewhere")
    with pytest.raises(Conflict, match=r"running on runner elsewhere, whose driver beat \d+ s ago.*hopper jobs cancel"):
        jobs.prepare_resume(ctx, j, queue=False)
    assert ctx.store.jobs.get(j).runner == "runner elsewhere"
    # silent for longer than stale_job_seconds (a killed driver): taken over
    ctx.store.jobs.update(j, heartbeat_at=datetime.now(timezone.utc) - timedelta(seconds=600))
    assert jobs.prepare_resume(ctx, j, queue=False).status == JobStatus.RUNNING
    assert ctx.store.jobs.get(j).runner == driver_name()
    # a completed job: handed back as it is (the CLI then runs nothing)
    done = ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, status=JobStatus.COMPLETED).id
    before = ctx.store.jobs.get(done)
    assert jobs.prepare_resume(ctx, done, queue=False).status == JobStatus.COMPLETED
    assert ctx.store.jobs.get(done) == before


def test_a_heartbeat_keeps_the_name_of_the_runner_that_claimed_the_job(ctx):
    j = ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}).id
    assert ctx.store.jobs.claim(j, runner="runner host/1")
    assert ctx.store.jobs.heartbeat(j, "host/2")  # its driver, in an actor of another pid
    assert ctx.store.jobs.get(j).runner == "runner host/1"
    k = ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, status=JobStatus.RUNNING).id
    assert ctx.store.jobs.heartbeat(k, "host/2") and ctx.store.jobs.get(k).runner == "host/2"  # none before


@pytest.mark.parametrize("status", [JobStatus.QUEUED, JobStatus.RUNNING])
def test_a_job_that_may_still_write_rows_is_not_deleted(ctx, status):
    j = ctx.store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, status=status).id
    with pytest.raises(Conflict, match=f"{status.value}: cancel it before deleting it"):
        jobs.delete_job(ctx, j)
    assert ctx.store.jobs.get(j).status == status  # still there, untouched


def test_listing_pages_and_filters(ctx):
    ids = [jobs.submit_optimise(ctx, _req()).id for _ in range(3)]
    jobs.cancel_job(ctx, ids[0])
    page = jobs.list_jobs(ctx, jobs.JobsQuery(limit=2))
    assert page.total == 3 and [j.id for j in page.items] == ids[::-1][:2]
    assert [j.id for j in jobs.list_jobs(ctx, jobs.JobsQuery(status=JobStatus.CANCELLED)).items] == [ids[0]]


def test_a_paper_job_is_reported_beside_the_paper(ctx, paper_job):
    r = jobs.job_report(ctx, paper_job)
    assert r.paper is not None and r.paper.off_fixed_point == 588
    # the paper's own table, compared with itself: its figures
    assert round(100 * r.paper.feasible_off_fixed_point, 1) == 88.6 == round(100 * r.paper.paper_feasible_off_fixed_point, 1)
    assert len(r.fixed_points) == 7 and all(f.paper_feasible is not None for f in r.fixed_points)


def test_a_table_unlike_the_papers_is_reported_unlike_it(ctx, paper_job, paper_table):
    from sqlalchemy import select, update

    from db.models import Sample

    # 30 solved rows off the fixed point made infeasible, and 40 others solved 10 % dearer
    with ctx.store.engine.begin() as c:
        ids = list(c.scalars(select(Sample.id).where(Sample.job_id == paper_job, Sample.level > 0,
                                                     Sample.feasible.is_(True)).order_by(Sample.id)))
        c.execute(update(Sample).where(Sample.id.in_(ids[:30])).values(feasible=False))
        c.execute(update(Sample).where(Sample.id.in_(ids[30:70])).values(step_mcot=Sample.step_mcot * 1.1))
    r = jobs.job_report(ctx, paper_job).paper
    t = paper_table
    off, solved = t["level"] > 0, t["snopt_exitflag"] == 1
    assert r.off_fixed_point == int(off.sum()) == 588
    assert r.paper_feasible_off_fixed_point == pytest.approx((off & solved).sum() / 588, abs=1e-12)
    assert r.feasible_off_fixed_point == pytest.approx(((off & solved).sum() - 30) / 588, abs=1e-12)
    assert r.both_solved == int(solved.sum()) - 30
    assert r.mcot_within_0p5pct == pytest.approx((r.both_solved - 40) / r.both_solved, abs=1e-12)
    assert r.mcot_ratio_max == pytest.approx(1.1, rel=1e-9) and r.mcot_ratio_median == pytest.approx(1.0, abs=1e-12)


def test_run_a_small_job_here(ctx, ray_cluster):
    j = jobs.submit_optimise(ctx, _req(), run_here=True).id
    seen = []
    out = run_job(ctx, j, on_progress=lambda p: seen.append(p.n_done))
    assert out.n_done == 6 and seen[-1] == 6
    r = jobs.job_report(ctx, j)
    assert r.status == JobStatus.COMPLETED and r.paper is None and r.fixed_points[0].n_feasible == 6
