"""Inspection, validation and the database check, once, against SQLite and Postgres."""

import numpy as np
import pytest
from sqlalchemy import text

from service.runner.drivers import run_job
from service.usecases import database, inspection, model, validation
from service.usecases.errors import NotFound


def test_samples_and_export(ctx, paper_job):
    page = inspection.samples(ctx, inspection.SamplesQuery(job_id=paper_job, limit=100, offset=700))
    assert page.total == 735 and len(page.items) == 35
    fp = inspection.fixed_points(ctx)[0]
    one = inspection.samples(ctx, inspection.SamplesQuery(fixed_point_id=fp.id, feasible=False, limit=1000))
    assert all(r.fixed_point_id == fp.id and not r.feasible for r in one.items)
    rows = list(inspection.export_rows(ctx, inspection.ExportQuery(job_id=paper_job, fixed_point_id=fp.id)))
    assert len(rows) == 105 and {(r.fixed_xdot, r.fixed_y) for r in rows} == {(fp.xdot, fp.y)}
    for q in (inspection.SamplesQuery(job_id=paper_job + 1), inspection.SamplesQuery(fixed_point_id=10**6)):
        with pytest.raises(NotFound):
            inspection.samples(ctx, q)
    with pytest.raises(NotFound, match="no job with id"):
        inspection.export_rows(ctx, inspection.ExportQuery(job_id=paper_job + 1))
    st = inspection.stats(ctx)
    assert st.samples == 735 and st.feasible_samples == 668 and st.jobs_by_status == {"completed": 1}


def test_every_filter_narrows_the_rows_the_same_way_for_pages_and_csv(ctx, paper_job, paper_table):
    t = paper_table
    fp = next(f for f in inspection.fixed_points(ctx) if (f.xdot, f.y) == (3.0, 1.5))
    in_table = (t["fixed_xdot"] == 3.0) & (t["fixed_y"] == 1.5)
    cases = [  # (filter, rows of the reference table it must select)
        (dict(fixed_xdot=3.0, fixed_y=1.5), in_table),
        (dict(fixed_point_id=fp.id, level=0.0), in_table & (t["level"] == 0)),  # the centre rows: 21 per fixed point
        (dict(job_id=paper_job, feasible=False), t["snopt_exitflag"] != 1),
        (dict(fixed_xdot=3.0 + 1e-12, fixed_y=1.5, level=1.0, feasible=True),
         in_table & (t["level"] == 1.0) & (t["snopt_exitflag"] == 1)),
    ]
    for f, expected in cases:
        page = inspection.samples(ctx, inspection.SamplesQuery(**f, limit=1000))
        csv_rows = list(inspection.export_rows(ctx, inspection.ExportQuery(**f)))
        per_job = list(inspection.export_rows(ctx, inspection.RowsFilter(**{k: v for k, v in f.items()
                                                                             if k != "job_id"}), job_id=paper_job))
        assert page.total == len(page.items) == len(csv_rows) == len(per_job) == int(expected.sum()), f
        assert sorted((r.xdot, r.y) for r in page.items) == sorted((r.xdot, r.y) for r in csv_rows)
        assert all((r.fixed_xdot, r.fixed_y) == (fp.xdot, fp.y) for r in page.items) or "job_id" in f
    assert int((in_table & (t["level"] == 0)).sum()) == 21
    with pytest.raises(NotFound, match=r"no fixed point at \(3.6, 1.5\)"):
        inspection.samples(ctx, inspection.SamplesQuery(fixed_xdot=3.6, fixed_y=1.5))
    with pytest.raises(ValueError, match="give both or neither"):
        inspection.SamplesQuery(fixed_xdot=3.0)
    assert inspection.fixed_point(ctx, fp.id) == fp
    with pytest.raises(NotFound, match="no fixed point with id"):
        inspection.fixed_point(ctx, 10**6)


def test_a_policy_names_its_training_job_and_the_jobs_it_was_fitted_to(ctx, trained, paper_job):
    p = inspection.policy(ctx, trained.policy_id)
    assert p.trained_on == [paper_job] and p.train_job_id is None  # trained in-process, not by a job
    assert inspection.latest_policy(ctx) == p
    with pytest.raises(NotFound, match="no policy with id"):
        inspection.policy(ctx, 10**6)


def test_validation_puts_the_papers_figures_beside_ours(ctx, trained):
    rep, _ = validation.validate_policy(ctx, validation.ValidateRequest(fixed_points=[(7.0, 1.3), (3.0, 1.5)],
                                                                        grid=(3, 8), steps=1))
    assert rep.policy_id == trained.policy_id
    assert rep.rows[0].paper_policy.below_0_3 == 0.980 and rep.rows[1].paper_policy is None
    # ours: the trained policy's one step from each of the 24 states, simulated on the reference path
    from workers.model.lyapunov import OrbitalLyapunov
    from workers.policy import load_checkpoint_file
    from workers.validate import validation_states

    policy, lyapunov = load_checkpoint_file(trained.path), OrbitalLyapunov()
    for row, fp in zip(rep.rows, [(7.0, 1.3), (3.0, 1.5)]):
        x0 = validation_states(fp, (3, 8), lyapunov)
        xi = np.tile(fp, (len(x0), 1))
        b = model.simulate(x0, policy(xi, x0), reference=True)
        v1 = np.where(b.ok, lyapunov.value(b.next_states, np.array(fp)), np.inf)
        assert row.n == 24 == len(x0) and row.failed_steps == int((~b.ok).sum())
        assert (row.below_0_1, row.below_0_3) == (np.mean(v1 < 0.1), np.mean(v1 < 0.3))
        assert row.max_v_next == pytest.approx(float(v1.max()), rel=1e-6)


def test_check_passes_on_a_true_store_and_finds_each_kind_of_damage(ctx, trained, paper_job, ray_cluster):
    from service.usecases import jobs

    def failing():
        return {i.name for i in database.check_store(ctx).items if not i.ok}

    # The paper's own rows under our model are not ours to vouch for (their level-0 rows use their
    # solver's theta, not theta*): the check says so.
    assert failing() == {"every feasible row re-simulates within its decay bound"}
    with ctx.store.engine.begin() as c:
        c.execute(text("DELETE FROM samples WHERE job_id = :j"), {"j": paper_job})
    ctx.store.jobs.refresh_counts(paper_job)
    ours = jobs.submit_optimise(ctx, jobs.OptimiseJobRequest(fixed_points=[(3.0, 1.5)], grid=(3, 5)), run_here=True)
    run_job(ctx, ours.id)
    report = database.check_store(ctx)
    assert report.ok and report.items[3].checked == 15 and report.items[4].checked == 1
    with ctx.store.engine.begin() as c:
        c.execute(text("UPDATE jobs SET n_done = n_done + 1 WHERE id = :j"), {"j": paper_job})
    assert failing() == {"optimisation jobs' counts equal their rows"}
    ctx.store.jobs.refresh_counts(paper_job)
    with ctx.store.engine.begin() as c:
        c.execute(text("UPDATE fixed_points SET theta_star = theta_star + 0.01 WHERE id = "
                       "(SELECT min(id) FROM fixed_points)"))
    assert failing() == {"every fixed point's theta* reproduces its cycle"}
    with ctx.store.engine.begin() as c:
        c.execute(text("UPDATE fixed_points SET theta_star = theta_star - 0.01 WHERE id = "
                       "(SELECT min(id) FROM fixed_points)"))
        c.execute(text("UPDATE samples SET theta = theta + 0.05 WHERE id = (SELECT min(id) FROM samples)"))
    assert failing() == {"every feasible row re-simulates within its decay bound"}
    with ctx.store.engine.begin() as c:
        c.execute(text("UPDATE samples SET theta = theta - 0.05 WHERE id = (SELECT min(id) FROM samples)"))
        c.execute(text("UPDATE policies SET sha256 = :s"), {"s": "0" * 64})
    assert failing() == {"every policy's bytes match their sha256"}
