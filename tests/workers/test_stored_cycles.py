"""Limit cycles read from the store (issue 33): a job whose fixed points' cycles are stored (same robot, same
apex, same model parameters, found by the current method) reads them instead of recomputing them, and its
table is the recomputing job's digit for digit; a row of another robot, or of no recorded method (stored
before migration 0014, or by another method), is not read, as its wrong theta* would show in the rows."""

from __future__ import annotations

import dataclasses

from db.records import SOLVED_COLUMNS, JobStatus
from workers.fanout import run_optimise_job
from workers.jobspec import OptimiseJobSpec
from workers.model import LIMIT_CYCLE_VERSION, find_limit_cycle
from workers.model.robot import PAPER

SPEC = dict(fixed_points=[(3.0, 1.5), (4.0, 1.4)], sampler={"kind": "grid", "levels": 3, "angles": 4}, chunk_size=4)
#: Every column a solve fills but its time: what the store holds of the table.
TABLE_COLUMNS = [c for c in SOLVED_COLUMNS if c != "solve_time"]


def _run(store, robot_id: int = 1) -> tuple[int, list[tuple]]:
    spec = OptimiseJobSpec(**SPEC)
    job_id = store.jobs.create(kind="optimise", parameters=spec.as_dict(), n_total=spec.n_total, robot_id=robot_id).id
    run_optimise_job(store, job_id)
    job = store.jobs.get(job_id)
    assert job.status == JobStatus.COMPLETED and job.n_done == spec.n_total
    rows = sorted((r.fixed_xdot, r.fixed_y, *(getattr(r, c) for c in TABLE_COLUMNS))
                  for r in store.samples.page(job_id=job_id, limit=10_000))
    return job.result["stored_cycles"], rows


def _params() -> dict:
    return OptimiseJobSpec(**SPEC).settings["params"]


def test_a_stored_cycle_is_read_and_gives_the_same_table_digit_for_digit(store, ray_cluster):
    computed, first = _run(store)
    assert computed == 0  # an empty store: every cycle computed, then stored with its method
    cycles = store.fixed_points.list()
    assert len(cycles) == 2 and {c.cycle_version for c in cycles} == {LIMIT_CYCLE_VERSION}
    for c in cycles:  # the stored float is the one find_limit_cycle returns (the store round-trips it exactly)
        assert c.theta_star == find_limit_cycle(c.xdot, c.y, PAPER.params).theta
    read, second = _run(store)
    assert read == 2 and second == first  # == on floats: every digit
    assert len(first) == 24 and any(r[2] != 0.0 for r in first)  # rows off the fixed point, not only the cycle


def test_a_row_of_no_recorded_method_is_recomputed_and_restamped(store, ray_cluster):
    _, truth = _run(store)
    a, b = store.fixed_points.list()
    # a row as stored before migration 0014 (no method), with a theta* the rows would show if it were read
    store.fixed_points.upsert(xdot=a.xdot, y=a.y, theta_star=a.theta_star + 1e-3, cycle_mcot=a.cycle_mcot,
                              params=_params(), cycle_version=None)
    store.fixed_points.upsert(xdot=b.xdot, y=b.y, theta_star=b.theta_star + 1e-3, cycle_mcot=b.cycle_mcot,
                              params=_params(), cycle_version="an older method")
    read, rows = _run(store)
    assert read == 0 and rows == truth
    assert {(c.theta_star, c.cycle_version) for c in store.fixed_points.list()} == {
        (a.theta_star, LIMIT_CYCLE_VERSION), (b.theta_star, LIMIT_CYCLE_VERSION)}


def test_another_robots_cycle_is_not_read(store, ray_cluster):
    _, truth = _run(store)
    # a robot of the same model parameters (other actuator limits): its cycles are its own rows
    twin = store.robots.add(dataclasses.replace(PAPER, name="twin", p_c_max=9000.0).as_dict()).id
    with store.engine.begin() as c:
        c.exec_driver_sql("DELETE FROM samples")
        c.exec_driver_sql("DELETE FROM fixed_points")
    for fp in SPEC["fixed_points"]:
        lc = find_limit_cycle(*fp, PAPER.params)
        store.fixed_points.upsert(xdot=fp[0], y=fp[1], theta_star=lc.theta + 1e-3, cycle_mcot=lc.mcot,
                                  params=_params(), robot_id=twin, cycle_version=LIMIT_CYCLE_VERSION)
    read, rows = _run(store)
    assert read == 0 and rows == truth
    assert store.fixed_points.count(robot_id=1) == 2 and store.fixed_points.count(robot_id=twin) == 2
