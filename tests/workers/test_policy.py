"""Training, checkpoints and validation of the policy."""

import numpy as np
import pytest

from tests.helpers import store_paper_table
from workers.model import apex_map, find_limit_cycle, orbital_lyapunov
from workers.policy import CheckpointError, load_checkpoint, load_checkpoint_file, load_policy, to_checkpoint
from workers.train import TrainConfig, baseline_loss, fit_policy, load_training_rows, train_policy
from workers.validate import BIN_EDGES, fig5_bins, validate_controller

QUICK = TrainConfig(epochs=150, lbfgs_iterations=50, hidden=(32, 32), ensemble=2, validation_points=((3.0, 1.5),))


@pytest.fixture
def paper_store(store):
    store_paper_table(store)
    return store


def test_training_lowers_the_loss_and_beats_the_mean(paper_store):
    data = load_training_rows(paper_store)
    assert len(data) == 521  # the rows their solver solved, off the fixed point (V = 0 rows are left out)
    tensors, meta, history = fit_policy(data, QUICK)
    assert history[-1] < 0.1 * history[0]
    # against predicting the mean control: compare plain MSE of the normalised controls
    pol = load_checkpoint(to_checkpoint(tensors, {**meta, "x": 1}))
    lo, hi = pol.u_lo, pol.u_hi
    mse = float((((pol(data.x_i, data.x_k) - data.u) / (hi - lo)) ** 2).sum(1).mean())
    assert mse < 0.75 * baseline_loss(data)


def test_training_is_deterministic(paper_store):
    data = load_training_rows(paper_store)
    a, _, ha = fit_policy(data, QUICK)
    b, _, hb = fit_policy(data, QUICK)
    assert ha == hb and all(np.array_equal(a[k], b[k]) for k in a)


def test_checkpoint_round_trip_and_refusals(paper_store, tmp_path):
    out = train_policy(paper_store, config=QUICK, checkpoint_dir=tmp_path)
    row = paper_store.policies.get(out.policy_id)
    assert row.sha256 == out.sha256 and row.meta["trained_on"]["n_rows"] == 521  # solved, off the fixed point
    assert row.path == out.path
    from_db = load_policy(paper_store)
    from_file = load_checkpoint_file(out.path)
    xi = np.tile([3.0, 1.5], (50, 1))
    xk = xi + np.random.default_rng(0).normal(0, 0.2, (50, 2))
    ref = from_db(xi, xk)
    assert np.array_equal(ref, from_file(xi, xk))  # bit-identical
    assert np.array_equal(ref, load_checkpoint(row.checkpoint, row.sha256)(xi, xk))
    assert (ref[:, 1:] >= 0).all()  # P_c, P_r >= 0 by construction
    blob = row.checkpoint
    with pytest.raises(CheckpointError, match="sha256 is .* expected .*truncated or altered"):
        load_checkpoint(blob, "0" * 64)
    with pytest.raises(CheckpointError, match="truncated or altered"):
        load_checkpoint(blob[:-100], row.sha256)
    with pytest.raises(CheckpointError, match="not a readable safetensors file"):
        load_checkpoint(blob[:-100])
    # a tampered file next to its .sha256 is refused too
    bad = tmp_path / "policy-bad.safetensors"
    bad.write_bytes(blob[:-1] + bytes([blob[-1] ^ 1]))
    (tmp_path / "policy-bad.sha256").write_text(row.sha256 + "  policy-bad.safetensors\n")
    with pytest.raises(CheckpointError, match="sha256"):
        load_checkpoint_file(bad)


def test_latest_is_the_newest_valid(paper_store, tmp_path):
    a = train_policy(paper_store, config=QUICK, checkpoint_dir=tmp_path).policy_id
    b = train_policy(paper_store, config=QUICK, checkpoint_dir=tmp_path).policy_id
    assert paper_store.policies.latest_id() == b
    paper_store.policies.mark_invalid(b)
    assert load_policy(paper_store).policy_id == a


def test_validation_of_the_papers_policy_reproduces_their_figures(paper_policy_test):
    # A known policy: the paper's own controls on (7, 1.3). Our model simulates them, and the
    # figures must be the ones measured from their file (shared/reference/README.md).
    t = paper_policy_test
    states = np.c_[t["xdot"], t["y"]]
    table = {tuple(s): u for s, u in zip(map(tuple, states), np.c_[t["theta"], t["p_c"], t["p_r"]])}
    ctrl = lambda x_i, x_k: np.array([table[tuple(x)] for x in x_k])
    r = validate_controller(ctrl, (7.0, 1.3), states=states, steps=0)
    assert r.n == 450
    assert round(100 * r.below_0_3, 1) == 98.0 and round(100 * r.below_0_1, 1) == 67.6
    assert round(100 * r.decreased, 1) == 99.8 and round(r.max_v_next, 3) == 0.349


def test_validation_bins_match_a_hand_computed_case():
    # The passive limit cycle's control everywhere: compute V_k+1 by hand and bin it.
    lc = find_limit_cycle(3.0, 1.5)
    ctrl = lambda x_i, x_k: np.tile([lc.theta, 0.0, 0.0], (len(x_k), 1))
    r = validate_controller(ctrl, (3.0, 1.5), grid=(3, 8), steps=0)
    ic_states = np.array([[3.0 + np.sqrt(c) * np.cos(p), 1.5 + 0.3 * np.sqrt(c) * np.sin(p)]
                          for c in (0.0, 0.5, 1.0) for p in np.linspace(0, 2 * np.pi, 8)])
    b = apex_map(ic_states, np.tile([lc.theta, 0.0, 0.0], (24, 1)), method="reference")  # not validate's own path
    v = np.where(b.ok, orbital_lyapunov(b.next_states, (3.0, 1.5)), np.inf)
    counts = [int(((v >= lo) & (v < hi)).sum()) for lo, hi in zip(BIN_EDGES, BIN_EDGES[1:])]
    assert r.n == 24 and r.bins == [c / 24 for c in counts] == fig5_bins(v)
    assert r.below_0_1 == np.mean(v < 0.1)
