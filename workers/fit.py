"""The network fit behind the training job: mini-batch Adam with early stopping on a held-out split, then an
L-BFGS polish (on a seeded lbfgs_max_rows of the training rows where the table is larger).

The rows are split once (seeded) into a training part and a held-out part. Adam takes shuffled mini-batches of
the training part; every `check` steps (at least an epoch) the held-out loss is measured: when it has not set a
new best (by a relative min_improvement) for `plateau` checks the learning rate is halved, and after `halvings`
halvings (or `epochs` passes) the fit stops. The weights of the best check are kept, so the table's size decides
how long a fit runs: full-batch Adam over a fixed 1,500 epochs cost 1.3 s an epoch on 244,227 rows (about 2 h).
L-BFGS then runs in chunks on the training part (a seeded lbfgs_max_rows of it on a larger table) and stops as
soon as the held-out loss stops falling.
A table of at most refit_max_rows (off by default) can then be fitted again on every row, the same schedule
replayed to the step and iteration the held-out rows chose (measured on the paper's table: no gain on Fig. 5).
A table of at most full_batch_max_rows is fitted as before: full-batch Adam over a cosine schedule, then L-BFGS,
no rows held out. There every row counts (the paper's 7 cycles are Fig. 5's own: the held-out fit, refitted or not,
gave (7, 1.3) 81.6-81.8 % below 0.1 against 90.4 %; on the dense table 99.1 % against 100 %).

Members are independent: they run in parallel threads, each op on one torch thread, so a fit is the same
whatever the CPUs given (checked in tests/workers/test_fit.py).
"""

from __future__ import annotations

import hashlib
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

#: Below this many rows no held-out split is made (the training loss is watched instead).
MIN_SPLIT_ROWS = 20
LBFGS_CHUNK = 50  # L-BFGS iterations between held-out checks


def split_rows(n: int, fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(training rows, held-out rows): disjoint sorted indices covering range(n), drawn by a seeded permutation."""
    k = int(round(fraction * n)) if n >= MIN_SPLIT_ROWS else 0
    perm = np.random.default_rng([seed, 1]).permutation(n)  # its own stream: not the sample's default_rng(seed)
    return np.sort(perm[k:]), np.sort(perm[:k])


def split_meta(held: np.ndarray, n: int, fraction: float, seed: int) -> dict:
    """How the split was drawn, stated in the checkpoint (the indices are rows of the table as trained on)."""
    return {"rule": "numpy.random.default_rng([seed, 1]).permutation(n_rows)[:n_held_out]", "seed": seed,
            "fraction": fraction, "n_rows": n, "n_train": n - len(held), "n_held_out": len(held),
            "held_out_sha256": hashlib.sha256(np.asarray(held, dtype=np.int64).tobytes()).hexdigest()}


def _forward(layers, act, x):
    import torch

    for j, layer in enumerate(layers):
        x = layer(x)
        if j < len(layers) - 1:
            x = act(x)
    return torch.sigmoid(x)


def _objective(layers, act, config, part):
    """The loss on rows `part` = (X, T, Wt, R): linearised V of the next apex state, plus the MSE pull to u*."""
    import torch

    X, T, Wt, R = part
    d = _forward(layers, act, X) - T
    e = torch.einsum("nac,nc->na", Wt, d) + config.pull * R
    return (e ** 2).sum(1).mean() + config.mse_weight * (d ** 2).sum(1).mean()


class _Watch:
    """The held-out loss (the training loss when there is no held-out part) and the weights at its best."""

    def __init__(self, layers, act, config, monitor):
        self.layers, self.act, self.config, self.monitor = layers, act, config, monitor
        self.best, self.state, self.since, self.at = math.inf, None, 0, 0

    def check(self, at: int = 0) -> bool:
        """Measure; True when the loss set a new best by the configured margin."""
        import torch

        with torch.no_grad():
            v = float(_objective(self.layers, self.act, self.config, self.monitor))
        significant = v < self.best * (1.0 - self.config.min_improvement)
        if v < self.best:
            self.best, self.at = v, at
            self.state = {k: t.detach().clone() for k, t in self.layers.state_dict().items()}
        self.since = 0 if significant else self.since + 1
        return significant

    def restore(self) -> None:
        if self.state is not None:
            self.layers.load_state_dict(self.state)


def _adam(layers, act, config, train, watch: _Watch | None, seed: int, replay: dict | None = None) -> dict:
    """Mini-batch Adam stopped by `watch`; or (replay: a watched run's steps and halvings) that run's schedule."""
    import torch

    n = len(train[0])
    batch = min(config.batch_size, n)
    per_epoch = math.ceil(n / batch)
    every = max(per_epoch, config.check_steps)  # steps between checks: at least an epoch
    gen = torch.Generator().manual_seed(seed)
    lr = config.lr
    opt = torch.optim.Adam(layers.parameters(), lr=lr)
    step, halvings, stopped, epoch, halved_at = 0, 0, "epochs", 0, []
    if replay is not None and replay["best_step"] == 0:
        return {}
    if replay is None:
        watch.check()
    for epoch in range(1, config.epochs + 1):
        perm = torch.randperm(n, generator=gen)
        for i in range(0, n, batch):
            idx = perm[i:i + batch]
            opt.zero_grad()
            _objective(layers, act, config, tuple(a[idx] for a in train)).backward()
            opt.step()
            step += 1
            if replay is not None:
                if step == replay["best_step"]:
                    return {}
                halve = step in replay["halved_at"]
            elif step % every:
                continue
            else:
                watch.check(step)
                halve = watch.since >= config.plateau
            if halve:
                halvings = halvings + 1
                halved_at.append(step)
                if watch is not None:
                    watch.since = 0
                lr *= 0.5
                for g in opt.param_groups:
                    g["lr"] = lr
        if halvings > config.halvings:
            stopped = "plateau"
            break
    if replay is not None:
        return {}
    watch.check(step)
    watch.restore()
    return {"epochs": epoch, "steps": step, "batch_size": batch, "stopped": stopped, "lr_halvings": halvings,
            "best_step": watch.at, "halved_at": halved_at}


def _lbfgs(layers, act, config, train, watch: _Watch | None, iterations: int | None = None) -> int:
    """Full-batch quasi-Newton polish in chunks, kept while the watched loss falls (or, without a watch, these
    many iterations); the iterations of the weights kept."""
    import torch

    chunk = LBFGS_CHUNK if watch is not None else iterations
    opt = torch.optim.LBFGS(layers.parameters(), lr=1.0, max_iter=chunk, history_size=50,
                            tolerance_grad=1e-12, tolerance_change=1e-15, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = _objective(layers, act, config, train)
        loss.backward()
        return loss

    if watch is None:
        if iterations:
            opt.step(closure)
        return iterations or 0
    done, start = 0, watch.best
    while done < config.lbfgs_iterations:
        opt.step(closure)
        n_iter = int(opt.state[next(iter(layers.parameters()))].get("n_iter", 0))
        if n_iter == done or not watch.check(n_iter):  # converged, or the held-out loss stopped falling
            break
        done = n_iter
    watch.restore()
    return watch.at if watch.best < start else 0


def fit_full_batch(layers, act, config, rows):
    """A small table's fit, as before mini-batches: full-batch Adam over `epochs` (cosine schedule), then L-BFGS.
    On the paper's 588 rows the held-out fit fell short of it on Fig. 5 ((7, 1.3) < 0.1: 81.8 % against 90.4 %),
    on the dense 3,577 by up to 0.9 points."""
    import torch

    opt = torch.optim.Adam(layers.parameters(), lr=config.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=config.epochs, eta_min=config.lr * 1e-2)
    history = []
    for _ in range(config.epochs):
        opt.zero_grad()
        loss = _objective(layers, act, config, rows)
        loss.backward()
        opt.step()
        sched.step()
        history.append(float(loss.detach()))
    if config.lbfgs_iterations:
        _lbfgs(layers, act, config, rows, None, config.lbfgs_iterations)
        with torch.no_grad():
            history.append(float(_objective(layers, act, config, rows)))
    tensors = {f"layers.{j}.{k}": v.detach().numpy().copy() for j, layer in enumerate(layers)
               for k, v in layer.state_dict().items()}
    return tensors, history, {"full_batch": True, "epochs": config.epochs, "steps": config.epochs,
                              "batch_size": len(rows[0]), "stopped": "epochs",
                              "lbfgs_iterations": config.lbfgs_iterations, "held_out_loss": None}


def polish_rows(train, k: int, seed: int):
    """A seeded k of the training rows (in their order), for the L-BFGS polish of a table too large for it."""
    import torch

    idx = torch.randperm(len(train[0]), generator=torch.Generator().manual_seed(seed + 7_919))[:k].sort().values
    return tuple(a[idx] for a in train)


def fit_member(layers, act, config, train, held, seed: int, everything=None, again=None):
    """One network of the ensemble (its layers initialised by the caller): Adam, then L-BFGS on small tables;
    with `everything` (all the rows) and `again` (the same layers, initialised alike), refitted on all rows to
    the length the held-out rows chose. Returns (state tensors, loss history, what the fit did)."""
    import torch

    monitor = held if len(held[0]) else train
    watch = _Watch(layers, act, config, monitor)
    with torch.no_grad():
        history = [float(_objective(layers, act, config, train))]
    info = _adam(layers, act, config, train, watch, seed)
    info["lbfgs_iterations"] = 0
    if config.lbfgs_iterations:
        # A larger table is polished on a seeded lbfgs_max_rows of its training rows (a full-batch step on all of
        # them is an epoch), still stopped by the whole held-out part: on the whole box, the fit without it fell
        # short of a 12,000-row sample's fit on Fig. 5 ((7, 1.3) below 0.1: 87.1 % against 99.8 %).
        polish = train if len(train[0]) <= config.lbfgs_max_rows else polish_rows(train, config.lbfgs_max_rows, seed)
        info["lbfgs_iterations"] = _lbfgs(layers, act, config, polish, watch)
        info["lbfgs_rows"] = len(polish[0])
    with torch.no_grad():
        history.append(float(_objective(layers, act, config, train)))
        info["held_out_loss"] = float(_objective(layers, act, config, held)) if len(held[0]) else None
    info["refit"] = everything is not None
    if everything is not None:  # the split's held-out loss stays the estimate: the refit has seen those rows
        _adam(again, act, config, everything, None, seed, replay=info)
        _lbfgs(again, act, config, everything, None, iterations=info["lbfgs_iterations"])
        layers = again
        with torch.no_grad():
            history.append(float(_objective(layers, act, config, everything)))
    tensors = {f"layers.{j}.{k}": v.detach().numpy().copy() for j, layer in enumerate(layers)
               for k, v in layer.state_dict().items()}
    return tensors, history, info


def fit_members(config, sizes: list[int], train, held, everything=None, full_batch=None):
    """Every member: initialised in turn (torch's global seed, as before), fitted in parallel threads; refitted
    on `everything` (all the rows) when given; or, given `full_batch` (all the rows of a small table), fitted
    on it as before mini-batches."""
    import torch

    act = torch.tanh if config.activation == "tanh" else torch.nn.functional.silu

    def init(m):
        torch.manual_seed(config.seed + m)
        return torch.nn.ModuleList(torch.nn.Linear(a, b, dtype=torch.float64) for a, b in zip(sizes, sizes[1:]))

    nets = [init(m) for m in range(config.ensemble)]
    again = [init(m) if everything is not None else None for m in range(config.ensemble)]
    # Every member at once by default, also with fewer CPUs than members: torch releases the GIL in its ops, and 3
    # members on 2 cores took the dense table's fit from 110.0 s (2 at a time, then the third alone) to 81.2 s.
    workers = config.ensemble if config.cpus is None else config.cpus
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one torch thread per member: small ops gain nothing from more, and stay reproducible
    try:
        with ThreadPoolExecutor(max_workers=max(1, min(workers, config.ensemble))) as pool:
            if full_batch is not None:
                return list(pool.map(lambda m: fit_full_batch(nets[m], act, config, full_batch),
                                     range(config.ensemble)))
            return list(pool.map(lambda m: fit_member(nets[m], act, config, train, held, config.seed + m,
                                                      everything, again[m]), range(config.ensemble)))
    finally:
        torch.set_num_threads(threads)
