"""A job request's fixed points are checked for a limit cycle by a scan that loads the model's kernels; a fixed
point whose cycle the store already holds (the robot's, its parameters, the current method) has one, and is not
scanned again (issue 33: the fixed cost of `hopper optimise`). A request for a point without one still fails."""

from __future__ import annotations

from dataclasses import asdict

import pytest

import workers.model
from db.store import params_key
from db.store import Store
from service.settings import Settings
from service.usecases import jobs
from service.usecases.context import Context
from service.usecases.errors import InvalidRequest
from workers.model import LIMIT_CYCLE_VERSION
from workers.model.robot import PAPER, SMALL


@pytest.fixture
def ctx(tmp_path):
    url = f"sqlite:///{tmp_path / 'hopper.db'}"
    store = Store(url)
    store.migrate()
    yield Context(Settings(database_url=url, run_jobs=False), store)
    store.close()


def _request(*fps) -> jobs.OptimiseJobRequest:
    return jobs.OptimiseJobRequest(fixed_points=list(fps), grid=(2, 4))


@pytest.mark.parametrize("robot", [PAPER, SMALL])
def test_the_lookup_uses_the_parameters_a_job_stores(robot):
    req = jobs.OptimiseJobRequest(paper=True, grid=(2, 4))
    spec = jobs.build_spec(_NoStore(), req, robot)
    assert params_key(spec.settings["params"]) == params_key(asdict(robot.params))


class _NoStore:
    """A context whose store holds no cycle (every fixed point scanned)."""

    class settings:  # noqa: N801 - what check_job_size reads
        max_job_solves = 10**6

    class store:  # noqa: N801
        class fixed_points:  # noqa: N801
            @staticmethod
            def stored_cycles(*args, **kwargs):
                return {}


def test_stored_cycles_are_not_scanned_and_a_point_without_one_still_fails(ctx, monkeypatch):
    spec = jobs.build_spec(ctx, _request((3.0, 1.5), (4.0, 1.4)))
    for fp, theta in (((3.0, 1.5), 0.227), ((4.0, 1.4), 0.3)):
        ctx.store.fixed_points.upsert(xdot=fp[0], y=fp[1], theta_star=theta, cycle_mcot=0.6,
                                      params=spec.settings["params"], cycle_version=LIMIT_CYCLE_VERSION)
    scanned = []
    real = workers.model.bracket_limit_cycles
    monkeypatch.setattr(workers.model, "bracket_limit_cycles", lambda fps, p: scanned.append(list(fps)) or real(fps, p))
    assert jobs.build_spec(ctx, _request((3.0, 1.5), (4.0, 1.4))).as_dict() == spec.as_dict()
    assert scanned == []
    with pytest.raises(InvalidRequest, match="no limit cycle"):
        jobs.build_spec(ctx, _request((3.0, 1.5), (-1.0, 1.4)))
    assert scanned == [[(-1.0, 1.4)]]
