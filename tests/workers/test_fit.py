"""The fit: a seeded held-out split, mini-batches with early stopping, the same fit whatever the CPUs, and
checkpoints written before early stopping still loading."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from workers.fit import split_rows
from workers.jobspec import TrainConfig
from workers.model.robot import PAPER
from workers.policy import load_checkpoint, to_checkpoint
from workers.reference_data import load_table
from workers.train import TrainingData, fit_policy
from workers.trajopt import Bounds

DATA = Path(__file__).resolve().parents[1] / "data"
SMALL = TrainConfig(hidden=(32, 32), ensemble=1, lbfgs_iterations=0, full_batch_max_rows=0, validation_points=())


@pytest.fixture(scope="module")
def paper_rows():
    """The authors' 521 solved rows off the fixed points, as training reads them from a store."""
    t = load_table()
    keep = (t["level"] > 0) & (t["snopt_exitflag"] == 1)
    pair = lambda a, b: np.c_[t[a][keep], t[b][keep]]
    return TrainingData(pair("fixed_xdot", "fixed_y"), pair("xdot", "y"), np.c_[t["theta"], t["p_c"], t["p_r"]][keep],
                        pair("next_xdot", "next_y"), [1], Bounds(theta=(0.0, 1.0)), PAPER.lyapunov(), PAPER.params)


def test_the_split_is_disjoint_complete_and_seeded():
    train, held = split_rows(1000, 0.1, seed=3)
    assert len(held) == 100 and not set(train) & set(held) and sorted({*train, *held}) == list(range(1000))
    again, other = split_rows(1000, 0.1, seed=3)[1], split_rows(1000, 0.1, seed=4)[1]
    assert np.array_equal(held, again) and not np.array_equal(held, other)
    assert len(split_rows(1000, 0.0, seed=3)[1]) == 0 and len(split_rows(10, 0.5, seed=3)[1]) == 0


def test_the_checkpoint_states_the_split(paper_rows):
    _, meta, _ = fit_policy(paper_rows, dataclasses.replace(SMALL, epochs=20))
    split = meta["fit"]["split"]
    _, held = split_rows(len(paper_rows), 0.1, 0)
    assert (split["n_rows"], split["n_held_out"], split["n_train"]) == (521, 52, 469)
    import hashlib
    assert split["held_out_sha256"] == hashlib.sha256(held.astype(np.int64).tobytes()).hexdigest()


def test_mini_batches_reach_the_held_out_loss_of_full_batch(paper_rows):
    # Same split, same network, same epochs cap: full-batch Adam for all of them (no stopping) against
    # batches of 64 that stop on the held-out rows; the held-out loss is the judge.
    full = dataclasses.replace(SMALL, epochs=1500, batch_size=10 ** 9, plateau=10 ** 9)
    mini = dataclasses.replace(SMALL, batch_size=64)
    _, mf, _ = fit_policy(paper_rows, full)
    _, mm, _ = fit_policy(paper_rows, mini)
    f, m = mf["fit"]["members"][0], mm["fit"]["members"][0]
    assert f["stopped"] == "epochs" and f["steps"] == 1500
    assert m["held_out_loss"] <= f["held_out_loss"]
    assert m["steps"] < 1500 * 8  # fewer than 1500 epochs of its batches: it stopped on the held-out loss


def test_early_stopping_stops_and_keeps_the_best_check(paper_rows):
    cfg = dataclasses.replace(SMALL, epochs=100_000, batch_size=128, halvings=2)
    _, meta, history = fit_policy(paper_rows, cfg)
    m = meta["fit"]["members"][0]
    assert m["stopped"] == "plateau" and m["epochs"] < 100_000 and m["lr_halvings"] == 3
    assert history[-1] < 0.1 * history[0]


def test_a_small_table_is_refitted_on_every_row(paper_rows):
    # The refit replays the split fit's schedule on all rows: it has seen the held-out rows, so it fits them
    # better than the fit that held them out (judged by the controls' error there, not by either fit's loss).
    cfg = dataclasses.replace(SMALL, epochs=300, lbfgs_iterations=100)
    split, ms, _ = fit_policy(paper_rows, cfg)
    every, me, _ = fit_policy(paper_rows, dataclasses.replace(cfg, refit_max_rows=10 ** 6))
    assert not ms["fit"]["members"][0]["refit"] and me["fit"]["members"][0]["refit"]
    _, held = split_rows(len(paper_rows), 0.1, 0)
    assert _error(every, me, paper_rows, held) < _error(split, ms, paper_rows, held)


def _error(tensors, meta, rows, idx) -> float:
    """The mean squared error of a fit's controls on rows idx, in units of the bounds."""
    lo, hi = np.array(meta["bounds"]["lo"]), np.array(meta["bounds"]["hi"])
    u = load_checkpoint(to_checkpoint(tensors, meta))(rows.x_i[idx], rows.x_k[idx])
    return float((((u - rows.u[idx]) / (hi - lo)) ** 2).sum(1).mean())


def test_the_fit_is_the_same_on_one_cpu_and_two(paper_rows):
    cfg = dataclasses.replace(SMALL, ensemble=2, epochs=40, lbfgs_iterations=20)
    a, _, ha = fit_policy(paper_rows, dataclasses.replace(cfg, cpus=1))
    b, _, hb = fit_policy(paper_rows, dataclasses.replace(cfg, cpus=2))
    assert ha == hb and all(np.array_equal(a[k], b[k]) for k in a)


def test_a_checkpoint_from_before_early_stopping_loads():
    # Written by the full-batch code (Adam 150 epochs, L-BFGS 50; hidden (8,), one member); its controls at
    # these states were recorded by that code's own loader.
    blob = (DATA / "policy-full-batch.safetensors").read_bytes()
    known = json.loads((DATA / "policy-full-batch.json").read_text())
    pol = load_checkpoint(blob, known["sha256"])
    # equal on the CPU that wrote them; another CPU's float kernels round differently (2.9e-16 on an Intel Xeon
    # against the AMD EPYC that recorded them)
    np.testing.assert_allclose(pol(np.array(known["x_i"]), np.array(known["x_k"])), np.array(known["u"]), rtol=1e-14)
    old = TrainConfig.from_dict(pol.meta["config"])  # its config (max_rows 12,000, no split) is read as it was
    assert old.max_rows == 12_000 and old.epochs == 150 and "fit" not in pol.meta


def test_a_small_table_is_fitted_as_before_mini_batches(paper_rows):
    # At most full_batch_max_rows: full-batch Adam and L-BFGS on every row, the old code's fit bit for bit (its
    # checkpoint above, fitted to the same rows read from a store: by fixed point, then the table's order).
    order = np.lexsort((np.arange(len(paper_rows)), paper_rows.x_i[:, 1], paper_rows.x_i[:, 0]))
    rows = dataclasses.replace(paper_rows, x_i=paper_rows.x_i[order], x_k=paper_rows.x_k[order],
                               u=paper_rows.u[order], x_next=paper_rows.x_next[order])
    old = load_checkpoint((DATA / "policy-full-batch.safetensors").read_bytes())
    cfg = TrainConfig(epochs=150, lbfgs_iterations=50, hidden=(8,), ensemble=1, validation_points=())
    tensors, meta, _ = fit_policy(rows, cfg)
    assert meta["fit"]["split"]["n_held_out"] == 0 and meta["fit"]["members"][0]["full_batch"]
    # bit for bit on the CPU that wrote the checkpoint; on another, the kernels' rounding moves the fitted weights
    # by 9e-13 of their largest (an Intel Xeon against the AMD EPYC that wrote it); one Adam epoch fewer moves the
    # first layer's by 6.4e-2, one L-BFGS iteration fewer by 1.1e-2 (measured there)
    for j, layer in enumerate(old.members[0]):
        for k, v in zip(("weight", "bias"), layer):
            w = tensors[f"members.0.layers.{j}.{k}"]
            assert np.max(np.abs(w - v)) <= 1e-10 * np.max(np.abs(v)), (j, k)


def test_a_table_too_large_for_lbfgs_is_polished_on_a_seeded_share_of_its_rows(paper_rows):
    # lbfgs_max_rows 200 of the 469 training rows: the polish runs on a seeded 200 (stated in the checkpoint), is
    # stopped by the whole held-out part, so its held-out loss is never above the fit without it, and is the same
    # polish every time.
    cfg = dataclasses.replace(SMALL, epochs=200, batch_size=64, lbfgs_iterations=300, lbfgs_max_rows=200)
    _, bare, _ = fit_policy(paper_rows, dataclasses.replace(cfg, lbfgs_iterations=0))
    a, polished, _ = fit_policy(paper_rows, cfg)
    b, _, _ = fit_policy(paper_rows, cfg)
    p, q = polished["fit"]["members"][0], bare["fit"]["members"][0]
    assert p["lbfgs_rows"] == 200 and p["lbfgs_iterations"] > 0
    assert p["held_out_loss"] < q["held_out_loss"]
    assert all(np.array_equal(a[k], b[k]) for k in a)
    from workers.fit import polish_rows
    import torch

    rows = (torch.arange(469.0)[:, None],)
    picked = polish_rows(rows, 200, seed=0)[0][:, 0]
    assert len(set(picked.tolist())) == 200 and bool((picked[1:] > picked[:-1]).all())  # 200 distinct, in order
    assert torch.equal(picked, polish_rows(rows, 200, seed=0)[0][:, 0])
    assert not torch.equal(picked, polish_rows(rows, 200, seed=1)[0][:, 0])
