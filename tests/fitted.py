"""One policy fitted to the paper's table for the whole test session, for the tests that need a good
policy and not their own: fitting one is most of such a test's time (minutes on a busy machine).
Fitted on first use, in a temporary folder removed at exit."""

from __future__ import annotations

import atexit
import functools
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np


@functools.cache
def fitted_row():
    """The stored row (checkpoint bytes, sha256, meta) of a policy fitted with tests.helpers.quick_policy."""
    from db.store import Store
    from tests.helpers import quick_policy

    folder = Path(tempfile.mkdtemp(prefix="hopper-fitted-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    quick_policy(folder)
    store = Store(f"sqlite:///{folder / 'h.db'}")
    try:
        return store.policies.get(None)
    finally:
        store.close()


def fitted_policy():
    """The fitted policy itself, loaded from its checkpoint (its policy_id that of the session's own store)."""
    from workers.policy import load_checkpoint

    row = fitted_row()
    return load_checkpoint(row.checkpoint, row.sha256, policy_id=row.id)


def add_fitted(store, checkpoint: bytes | None = None) -> int:
    """Store the fitted policy (or another checkpoint with its metadata) in `store` as a new policy: its id.
    The store should hold the paper's table (tests.helpers.store_paper_table), which it was fitted to."""
    from workers.policy import sha256_hex

    row = fitted_row()
    blob = checkpoint or row.checkpoint
    return store.policies.add(checkpoint=blob, sha256=sha256_hex(blob), meta=row.meta, n_rows=row.n_rows,
                              trained_on=row.trained_on)


def perturbed_checkpoint(scale: float = 0.02, seed: int = 0) -> bytes:
    """The fitted policy's checkpoint with every weight moved by about `scale` of itself: another policy
    whose controls differ everywhere, and about as good."""
    from safetensors import safe_open
    from safetensors.numpy import load

    from workers.policy import to_checkpoint

    row = fitted_row()
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "p.safetensors"
        path.write_bytes(row.checkpoint)
        with safe_open(str(path), framework="numpy") as f:
            meta = json.loads(f.metadata()["meta"])
    rng = np.random.default_rng(seed)
    return to_checkpoint({k: v * (1 + scale * rng.standard_normal(v.shape)) for k, v in load(row.checkpoint).items()},
                         meta)


def fitted_sqlite_store(folder: Path) -> Path:
    """A migrated SQLite store in folder holding the paper's table and the session's fitted policy: the CLI
    tests' shared store (each module makes one). Its file's path."""
    from db.store import Store
    from tests.helpers import store_paper_table

    path = folder / "h.db"
    store = Store(f"sqlite:///{path}")
    store.migrate()
    store_paper_table(store)
    add_fitted(store)
    store.close()
    return path
