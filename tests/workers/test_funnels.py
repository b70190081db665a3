"""Verified regions of attraction (workers/funnels.py): the bound, the level, a policy's c*, the job."""

import numpy as np
import pytest
from scipy.stats import binom

from db.records import JobKind, JobStatus
from tests.helpers import store_paper_table
from workers.funnels import (FunnelsJobSpec, clopper_pearson_lower, funnel_condition, funnel_samples,
                             submit_funnels_job, verified_level, verify_funnel)
from workers.funnels_job import run_funnels_job
from workers.model import OrbitalLyapunov
from workers.train import TrainConfig, train_policy

L = OrbitalLyapunov()


def test_clopper_pearson_is_the_binomial_tail_at_the_confidence():
    # all n met: the bound solves p^n = 1 - confidence
    assert clopper_pearson_lower(300, 300) == pytest.approx(0.05 ** (1 / 300), rel=1e-12)
    assert clopper_pearson_lower(0, 50) == 0.0
    # k of n: P(Bin(n, p_L) >= k) = 1 - confidence, the definition of the one-sided bound
    for k, n in ((1990, 2000), (95, 100), (3, 10)):
        p = float(clopper_pearson_lower(k, n))
        assert binom.sf(k - 1, n, p) == pytest.approx(0.05, abs=1e-9)
    # 299 samples all met do not bound the share above 0.99 at 95 %; 300 do (FunnelsJobSpec's minimum)
    assert clopper_pearson_lower(298, 298) < 0.99 < clopper_pearson_lower(300, 300)


def test_the_verified_level_is_the_largest_nested_set_that_passes():
    rng = np.random.default_rng(0)
    v = rng.uniform(0, 1, 4000)
    assert verified_level(v, np.ones_like(v, bool))[0] == v.max()
    met = v < 0.6  # everything beyond 0.6 fails: the level stops where failures pass 1 % minus the margin
    c_star, n_in, k_in, bound = verified_level(v, met)
    assert 0.6 < c_star < 0.61 and bound >= 0.99 and k_in == (v < 0.6).sum() and n_in == (v <= c_star).sum()
    centre = v < 0.05  # failures at the centre fail every nested set
    assert verified_level(v, ~centre) == (0.0, 0, 0, 0.0)


def test_the_condition_is_eq7_outside_the_floor_and_staying_inside_it():
    v_k = np.array([0.5, 0.5, 0.05, 0.05, 0.5])
    v_next = np.array([0.05, 0.051, 0.09, 0.11, np.nan])
    assert funnel_condition(v_k, v_next, L).tolist() == [True, False, True, False, False]


def test_samples_are_uniform_by_area_and_seeded():
    x = funnel_samples((3.0, 1.5), 1.0, 20_000, 7, L)
    v = L.value(x, np.array([3.0, 1.5]))
    assert v.max() <= 1.0 and abs(np.mean(v <= 0.25) - 0.25) < 0.01  # area grows as the level
    assert np.array_equal(x, funnel_samples((3.0, 1.5), 1.0, 20_000, 7, L))
    assert not np.array_equal(x, funnel_samples((3.0, 1.5), 1.0, 20_000, 8, L))


@pytest.fixture(scope="module")
def paper_store(tmp_path_factory):
    """The paper's table and a policy fitted to it with the default configuration (ensemble of 3)."""
    from db.store import Store
    from workers.policy import load_policy

    folder = tmp_path_factory.mktemp("funnels")
    store = Store(f"sqlite:///{folder / 'h.db'}")
    store.migrate()
    store_paper_table(store)
    train_policy(store, config=TrainConfig(validation_points=()), checkpoint_dir=folder / "ck")
    return store, load_policy(store)


@pytest.mark.slow  # paper_store: the default configuration's fit (89 s here)
def test_c_star_of_the_trained_policy_on_the_reference_path(paper_store):
    _, policy = paper_store
    r = verify_funnel(policy, (2.0, 1.6), n=600, method="reference")  # a point of the paper's table; solve_ivp on each
    assert r.method == "reference" and r.n == 600 and r.c == 1.0
    assert 0.5 < r.c_star <= r.c and r.lower_bound >= 0.99 and r.n_met_within <= r.n_within
    assert r.share_strict <= r.share_met  # the floor only relaxes the condition near the centre
    assert len(r.failures) == r.n - round(r.share_met * r.n)
    # the default, hybrid path: the same verification from the fast steps and a few reference ones
    h = verify_funnel(policy, (2.0, 1.6), n=600)
    assert h.method == "hybrid" and h.n_reference < 60
    assert (h.c_star, h.n_within, h.n_met_within, h.share_met, h.share_strict) == (
        r.c_star, r.n_within, r.n_met_within, r.share_met, r.share_strict)
    assert [f[:3] for f in h.failures] == [f[:3] for f in r.failures]


@pytest.mark.slow  # paper_store: the default configuration's fit (89 s here)
def test_c_star_is_reproducible_and_a_broken_policy_gets_far_less(paper_store):
    _, policy = paper_store
    a = verify_funnel(policy, (4.0, 1.6), method="fast")
    assert a.as_dict() | {"seconds": 0} == verify_funnel(policy, (4.0, 1.6), method="fast").as_dict() | {"seconds": 0}
    broken = verify_funnel(lambda x_i, x_k: 0.5 * policy(x_i, x_k), (4.0, 1.6), method="fast")
    assert a.c_star > 0.5 and broken.c_star < 0.1 * a.c_star and broken.share_met < 0.5


@pytest.mark.slow  # paper_store: the default configuration's fit (89 s here)
def test_the_online_solve_verifies_beyond_the_assumed_region(paper_store):
    from workers.control_laws import OnlineLaw
    from workers.funnels import ONLINE_SAMPLE_LEVEL

    _, policy = paper_store
    r = verify_funnel(OnlineLaw(policy).batch, (4.0, 1.6), name="online", c=ONLINE_SAMPLE_LEVEL, method="fast")
    assert r.controller == "online" and r.c == 4.0
    assert 1.0 < r.c_star <= 4.0 and r.lower_bound >= 0.99  # c* exceeds the c = 1 the paper assumes


@pytest.mark.slow  # paper_store: the default configuration's fit (89 s here)
def test_the_job_stores_c_star_per_fixed_point_and_resumes(paper_store, ray_cluster, db_url):
    from db.store import Store

    src, _ = paper_store
    store = Store(db_url)
    store.migrate()
    store_paper_table(store)
    record = src.policies.get(with_checkpoint=True)
    pid = store.policies.add(checkpoint=record.checkpoint, sha256=record.sha256, meta=record.meta,
                             n_rows=record.n_rows, trained_on=[])
    points = [(2.0, 1.6), (4.0, 1.6)]
    job_id = submit_funnels_job(store, pid, fixed_points=points, n=2000, method="fast")
    out = run_funnels_job(store, job_id)
    job = store.jobs.require(job_id)
    assert job.kind == JobKind.FUNNELS and job.status == JobStatus.COMPLETED and job.n_done == 2
    rows = store.funnels.list(pid)
    assert [r.fixed_point for r in rows] == points and all(0 < r.c_star <= 1 and r.n == 2000 for r in rows)
    assert [tuple(f["fixed_point"]) for f in out.results] == points
    direct = verify_funnel(store_policy(store, pid), (2.0, 1.6), n=2000, method="fast")
    assert rows[0].c_star == direct.c_star and rows[0].n_met_within == direct.n_met_within

    # a second job on the same points computes nothing (the stored ones are skipped) and keeps the rows
    again = submit_funnels_job(store, pid, fixed_points=points, n=2000, method="fast")
    run_funnels_job(store, again)
    assert [(r.job_id, r.c_star) for r in store.funnels.list(pid)] == [(job_id, r.c_star) for r in rows]
    # every fixed point of the table, by default
    spec = FunnelsJobSpec.from_dict(store.jobs.require(submit_funnels_job(store, pid)).parameters)
    assert len(spec.fixed_points) == 7
    store.close()


def store_policy(store, pid):
    from workers.policy import load_policy

    return load_policy(store, pid)


@pytest.mark.parametrize("change,message", [
    (dict(n=299), "n >= 300"), (dict(controller="magic"), "unknown funnel controller"),
    (dict(fixed_points=[]), "at least one fixed point"), (dict(c=0.0), "must be > 0"),
    (dict(method="rk45"), "unknown funnel method 'rk45' \\(one of hybrid, reference, fast\\)"),
])
def test_a_malformed_job_says_why(change, message):
    assert FunnelsJobSpec(policy_id=1, fixed_points=[(2.0, 1.6)]).method == "hybrid"  # the default
    with pytest.raises(ValueError, match=message):
        FunnelsJobSpec(**{"policy_id": 1, "fixed_points": [(2.0, 1.6)], **change})
