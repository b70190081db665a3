"""The model's use cases directly: one step per row, limit cycles and the policy's controls, against
the paper authors' own numbers."""

import numpy as np
import pytest

from service.usecases import model
from service.usecases.errors import InvalidRequest, Unavailable, WorkFailed
from tests.helpers import store_other_policy


def test_simulate_reproduces_the_paper_table(paper_table):
    t = paper_table
    rows = [10, 200, 400, 734]
    x = np.c_[t["xdot"][rows], t["y"][rows]]
    u = np.c_[t["theta"][rows], t["p_c"][rows], t["p_r"][rows]]
    for reference, tol in ((False, 1e-7), (True, 1e-10)):
        b = model.simulate(x, u, reference=reference)
        assert b.ok.all()
        assert np.abs(b.next_states - np.c_[t["next_xdot"][rows], t["next_y"][rows]]).max() < tol
        assert np.allclose(b.mcot, t["mcot"][rows], rtol=1e-6)


def test_simulate_reports_failed_steps_and_refuses_malformed_input():
    b = model.simulate(np.array([[2.0, 0.9]]), np.array([[0.1, 0.0, 0.0]]))
    assert not b.ok[0] and "touchdown" in b.reasons()[0]
    with pytest.raises(InvalidRequest, match="states row 0 column 1 is not a finite number"):
        model.simulate(np.array([[2.0, np.nan]]), np.array([[0.1, 0.0, 0.0]]))
    with pytest.raises(InvalidRequest, match="states has 1 rows but controls has 2"):
        model.simulate(np.array([[2.0, 1.3]]), np.zeros((2, 3)))


def test_limit_cycles_match_the_paper(paper_limit_cycles):
    c = paper_limit_cycles
    for xd, y, theta in zip(c["fixed_xdot"], c["fixed_y"], c["theta_star"]):
        lc = model.limit_cycle(float(xd), float(y))
        assert abs(lc.theta_star - theta) < 1e-9 and lc.one_step_error < 1e-9
    rows = model.paper_limit_cycles()
    assert len(rows) == 7 and max(abs(r.difference) for r in rows) < 1e-9
    with pytest.raises(WorkFailed, match="no limit cycle at xdot=-1: a forward gait needs xdot > 0"):
        model.limit_cycle(-1.0, 1.3)
    with pytest.raises(InvalidRequest, match="fixed point must be finite"):
        model.limit_cycle(float("nan"), 1.3)


def test_predict_needs_a_policy_and_uses_the_named_one(ctx, trained):
    from workers.policy import load_checkpoint_file

    x_i, x_k = np.array([[3.0, 1.5], [5.0, 1.6]]), np.array([[3.2, 1.45], [4.7, 1.7]])
    u, pid = model.predict(ctx, x_i, x_k)
    # the controls of the trained policy as its checkpoint file computes them (not the store's copy)
    assert pid == trained.policy_id and np.allclose(u, load_checkpoint_file(trained.path)(x_i, x_k), rtol=0, atol=1e-12)
    other = store_other_policy(ctx.store, trained.policy_id)  # newer, and answering differently
    latest, latest_id = model.predict(ctx, x_i, x_k)
    assert latest_id == other and np.abs(latest - u).max() > 1e-3
    named, named_id = model.predict(ctx, x_i, x_k, policy=pid)
    assert named_id == pid and np.array_equal(named, u)


def test_predict_without_a_policy_says_how_to_get_one(ctx):
    with pytest.raises(Unavailable, match="run `hopper train`"):
        model.predict(ctx, np.array([[3.0, 1.5]]), np.array([[3.2, 1.45]]))
