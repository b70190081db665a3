"""HOPPER_MAX_JOB_SOLVES holds for funnels jobs as for optimisation jobs (issue 28): fixed points x
states sampled per fixed point, refused before anything is stored, on both stores."""

import pytest

from db.records import JobKind
from service.usecases import jobs
from service.usecases.errors import InvalidRequest
from tests.helpers import store_paper_table


@pytest.fixture
def policy_id(ctx):
    """A policy row over the paper's table (7 fixed points); its checkpoint is never loaded here."""
    table = store_paper_table(ctx.store)
    return ctx.store.policies.add(checkpoint=b"unused", sha256="0" * 64, meta={}, n_rows=0, trained_on=[table])


def test_a_funnels_job_beyond_the_limit_is_refused_before_anything_is_stored(ctx, policy_id):
    n_before = ctx.store.jobs.count()
    points = [(round(0.01 * i, 2), 1.5) for i in range(1000)]
    req = jobs.FunnelsJobRequest(policy_id=policy_id, fixed_points=points, n=100_000)
    with pytest.raises(InvalidRequest, match=r"100,000,000 simulated states \(1000 fixed points x 100,000\); "
                                             r"the limit is 1,000,000 \(HOPPER_MAX_JOB_SOLVES\)"):
        jobs.submit_funnels(ctx, req)
    assert ctx.store.jobs.count() == n_before


def test_the_default_fixed_points_count_against_the_setting(ctx, policy_id):
    ctx.settings = ctx.settings.model_copy(update={"max_job_solves": 7 * 1000 - 1})
    with pytest.raises(InvalidRequest, match=r"7,000 simulated states \(7 fixed points x 1,000\); the limit is 6,999"):
        jobs.submit_funnels(ctx, jobs.FunnelsJobRequest(policy_id=policy_id, n=1000))
    ctx.settings = ctx.settings.model_copy(update={"max_job_solves": 7 * 1000})
    job = jobs.submit_funnels(ctx, jobs.FunnelsJobRequest(policy_id=policy_id, n=1000))  # at the limit: accepted
    assert job.kind == JobKind.FUNNELS and job.n_total == 7
