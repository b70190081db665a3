"""The optimisation job's typed sampler: stored old jobs still read (as the same initial conditions), the count is
one, and the paper's grid is recognised by value however its levels were given."""

from __future__ import annotations

import json

import numpy as np
import pytest

from db.records import JobKind
from service.usecases.job_requests import OptimiseJobRequest
from workers.jobspec import OptimiseJobSpec, build_optimise_spec
from workers.reference_data.compare import is_paper_grid
from workers.sampler import GridSampler, RandomSampler, read_sampler, requested_sampler

#: An optimisation job's parameters as the code before the typed sampler stored them (`hopper optimise
#: --fixed-point 3,1.5 --grid 2x4`): `levels` a count.
OLD_ROW = json.loads(
    '{"fixed_points": [[3.0, 1.5]], "sampler": {"kind": "grid", "levels": 2, "angles": 4}, "settings": {"lyapunov": '
    '{"s1": 1.0, "s2": 0.3, "c": 1.0, "alpha": 0.9}, "bounds": {"theta": [-0.5, 1.0], "p_c": [0.0, 10000.0], "p_r": '
    '[0.0, 10000.0]}, "params": {"m": 80.0, "g": 10.0, "l0": 1.0, "k": 32000.0, "eps": 0.01, "t_max": 2.0}, '
    '"gradients": "exact", "fd_step": 1e-06, "maxiter": 200, "ftol": 1e-10, "feasibility_tol": 1e-09}, '
    '"chunk_size": 35}')
#: The two other samplers it stored: explicit levels (`--levels 0.1,0.4`) and random.
OLD_LEVELS = {"kind": "grid", "levels": [0.1, 0.4], "angles": 4}
OLD_RANDOM = {"kind": "random", "n": 7, "seed": 3}


def _by_hand(fp, level_values, angles):
    """The grid's states from its definition (x_i + (s1 sqrt(V) cos phi, s2 sqrt(V) sin phi), level-major)."""
    return np.array([(fp[0] + np.sqrt(v) * np.cos(p), fp[1] + 0.3 * np.sqrt(v) * np.sin(p))
                     for v in level_values for p in np.linspace(0.0, 2 * np.pi, angles)])


def test_a_stored_old_job_reads_from_the_store_as_the_same_grid(store):
    job_id = store.jobs.create(kind=JobKind.OPTIMISE, parameters=OLD_ROW, n_total=8).id
    spec = OptimiseJobSpec.from_dict(store.jobs.get(job_id).parameters)
    assert spec.sampler == GridSampler(level_values=(0.0, 1.0), angles=4) and spec.n_total == 8
    ic = spec.initial_conditions((3.0, 1.5))
    np.testing.assert_allclose(ic.states, _by_hand((3.0, 1.5), (0.0, 1.0), 4), atol=1e-12)
    assert list(ic.ic_level) == [0.0] * 4 + [1.0] * 4
    # written back in the new form, it reads as the same job
    assert spec.as_dict()["sampler"] == {"kind": "grid", "level_values": [0.0, 1.0], "angles": 4}
    assert OptimiseJobSpec.from_dict(spec.as_dict()) == spec


def test_old_explicit_levels_and_random_samplers_read():
    assert read_sampler(OLD_LEVELS, c=1.0) == GridSampler(level_values=(0.1, 0.4), angles=4)
    random = read_sampler(OLD_RANDOM, c=1.0)
    assert random == RandomSampler(n=7, seed=3) and random.count == 7
    spec = OptimiseJobSpec(fixed_points=[(3.0, 1.5)], sampler=OLD_LEVELS)
    np.testing.assert_allclose(spec.initial_conditions((3.0, 1.5)).states, _by_hand((3.0, 1.5), (0.1, 0.4), 4),
                               atol=1e-12)
    with pytest.raises(ValueError, match=r"in \[0, c = 1.0\]"):
        OptimiseJobSpec(fixed_points=[(3.0, 1.5)], sampler={"kind": "grid", "levels": [0.5, 1.5], "angles": 4})
    with pytest.raises(ValueError, match="levels >= 1"):
        read_sampler({"kind": "grid", "levels": 0, "angles": 4}, c=1.0)


def test_a_request_counts_its_initial_conditions_once():
    fp = {"fixed_points": [[3.0, 1.5]]}
    assert OptimiseJobRequest(**fp).sampler().count == 5 * 21
    assert OptimiseJobRequest(**fp, grid=(3, 7), levels=[0.2, 0.4]).sampler().count == 2 * 7  # the levels given
    assert OptimiseJobRequest(**fp, random=11).sampler().count == 11


def test_the_paper_grid_is_recognised_by_value_however_its_levels_are_given():
    paper = lambda sampler: build_optimise_spec(paper=True, sampler=sampler)
    by_count = paper(requested_sampler(grid=(5, 21)))
    explicit = paper(requested_sampler(grid=(3, 21), levels=[0.0, 0.25, 0.5, 0.75, 1.0]))  # five given by hand
    assert is_paper_grid(by_count) and is_paper_grid(explicit)
    old = OptimiseJobSpec.from_dict({**by_count.as_dict(), "sampler": {"kind": "grid", "levels": 5, "angles": 21}})
    assert is_paper_grid(old)
    assert not is_paper_grid(paper(requested_sampler(grid=(5, 21), levels=[0.0, 0.25, 0.5, 0.75, 0.9])))
    assert not is_paper_grid(paper(requested_sampler(grid=(5, 20))))
    assert not is_paper_grid(paper(requested_sampler(grid=(5, 21), random=105)))


def test_random_samples_are_drawn_afresh_for_each_fixed_point_and_again_the_same_on_resume():
    points = [(3.0, 1.5), (2.0, 1.6), (4.0, 1.4)]
    spec = OptimiseJobSpec(fixed_points=points, sampler={"kind": "random", "n": 8, "seed": 3})

    def offsets(s, fp):  # in the ellipse's own coordinates ((x - x_i) / s1, (y - y_i) / s2), s1 = 1, s2 = 0.3
        return (s.initial_conditions(fp).states - np.asarray(fp)) / (1.0, 0.3)

    drawn = [offsets(spec, fp) for fp in points]
    for d in drawn:
        assert d.shape == (8, 2) and (np.sum(d ** 2, axis=1) <= 1.0 + 1e-12).all()  # inside V <= c = 1
    for i in range(len(points)):
        for j in range(i):
            assert not np.allclose(drawn[i], drawn[j]), f"fixed points {j} and {i} drew the same offsets"
    resumed = OptimiseJobSpec.from_dict(json.loads(json.dumps(spec.as_dict())))  # as the store gives it back
    for fp, d in zip(points, drawn):
        np.testing.assert_array_equal(offsets(resumed, fp), d)
