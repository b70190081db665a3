"""The learned policy u = f(x_i, x_k) and its checkpoints (shared by training and the service).

Features: the fixed point x_i, standardised over the training set, and the offset of x_k
from it in the ellipse's own units, ((xdot_k - xdot_i)/s1, (y_k - y_i)/s2). Outputs pass
through a sigmoid onto the job's bounds, so 0 <= P_c, P_r (and theta) by construction.

A checkpoint is a safetensors file: float64 weights plus a JSON header (architecture,
normalisation, bounds, the jobs and row count it was trained on, model parameters,
validation figures, timestamp). Nothing is ever unpickled. Inference runs in numpy, so a
service needs neither torch nor a GPU to answer, and one row costs a few microseconds.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "hopper-rrt-policy/1"


class CheckpointError(ValueError):
    """A checkpoint that must not be used: wrong checksum, truncated or malformed bytes."""


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass
class Policy:
    """A loaded policy: layers as numpy arrays, and everything needed to use it."""

    members: list[list[tuple[np.ndarray, np.ndarray]]]  # per ensemble member: (W (out, in), b (out,)) per layer
    activation: str
    feature_mean: np.ndarray  # (2,) mean of x_i over the training set
    feature_std: np.ndarray  # (2,)
    s: np.ndarray  # (s1, s2) of the Lyapunov function
    u_lo: np.ndarray  # (3,)
    u_hi: np.ndarray  # (3,)
    meta: dict
    sha256: str = ""
    policy_id: int | None = None

    def features(self, x_i: np.ndarray, x_k: np.ndarray) -> np.ndarray:
        return np.concatenate([(x_i - self.feature_mean) / self.feature_std, (x_k - x_i) / self.s], axis=-1)

    def __call__(self, x_i, x_k) -> np.ndarray:
        """Controls (N, 3) for fixed points x_i and states x_k, each (N, 2) or (2,)."""
        x_i = np.atleast_2d(np.asarray(x_i, dtype=np.float64))
        x_k = np.atleast_2d(np.asarray(x_k, dtype=np.float64))
        f = self.features(np.broadcast_to(x_i, x_k.shape), x_k)
        out = 0.0
        for weights in self.members:
            h = f
            last = len(weights) - 1
            for j, (w, b) in enumerate(weights):
                h = h @ w.T + b
                if j < last:
                    h = np.tanh(h) if self.activation == "tanh" else h / (1.0 + np.exp(-h))  # SiLU
            out = out + 1.0 / (1.0 + np.exp(-h))
        return self.u_lo + (self.u_hi - self.u_lo) * (out / len(self.members))


def to_checkpoint(tensors: dict[str, np.ndarray], meta: dict) -> bytes:
    """Serialise weights and metadata to safetensors bytes."""
    from safetensors.numpy import save

    return save({k: np.ascontiguousarray(v, dtype=np.float64) for k, v in tensors.items()},
                metadata={"format": FORMAT, "meta": json.dumps(meta, sort_keys=True)})


def load_checkpoint(data: bytes, expected_sha256: str | None = None, *, policy_id: int | None = None) -> Policy:
    """Check and load checkpoint bytes; CheckpointError says why a checkpoint is refused."""
    from safetensors import SafetensorError
    from safetensors.numpy import load

    digest = sha256_hex(data)
    if expected_sha256 is not None and digest != expected_sha256:
        raise CheckpointError(f"checkpoint refused: sha256 is {digest[:16]}..., expected {expected_sha256[:16]}... "
                              f"({len(data)} bytes; truncated or altered)")
    try:
        tensors = load(data)
        header_len = int.from_bytes(data[:8], "little")
        header = json.loads(data[8:8 + header_len])
        md = header.get("__metadata__", {})
    except (SafetensorError, ValueError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"checkpoint refused: not a readable safetensors file ({len(data)} bytes): {exc}") from None
    if md.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint refused: format {md.get('format')!r}, expected {FORMAT!r}")
    try:
        meta = json.loads(md["meta"])
        arch, norm, bounds = meta["architecture"], meta["normalisation"], meta["bounds"]
        n_layers, n_members, activation = int(arch["n_layers"]), int(arch.get("n_members", 1)), arch["activation"]
        scaling = (np.array(norm["feature_mean"]), np.array(norm["feature_std"]), np.array(norm["s"]),
                   np.array(bounds["lo"]), np.array(bounds["hi"]))
    except (KeyError, TypeError, ValueError) as exc:  # a crafted or damaged row: a clear refusal, not a 500
        raise CheckpointError(f"checkpoint refused: its metadata lacks or garbles {exc}") from None
    try:
        members = [[(tensors[f"members.{m}.layers.{j}.weight"], tensors[f"members.{m}.layers.{j}.bias"])
                    for j in range(n_layers)] for m in range(n_members)]
    except KeyError as exc:
        raise CheckpointError(f"checkpoint refused: tensor {exc} missing for the architecture it declares") from None
    feature_mean, feature_std, s, u_lo, u_hi = scaling
    return Policy(members=members, activation=activation, feature_mean=feature_mean, feature_std=feature_std, s=s,
                  u_lo=u_lo, u_hi=u_hi, meta=meta, sha256=digest, policy_id=policy_id)


def load_checkpoint_file(path: str | Path) -> Policy:
    """A checkpoint file, checked against the .sha256 file written beside it."""
    path = Path(path)
    data = path.read_bytes()
    side = path.with_suffix(".sha256")
    expected = side.read_text().split()[0] if side.exists() else None
    return load_checkpoint(data, expected)


def load_policy(store, policy: int | None = None) -> Policy:
    """A policy from the store's `policies` table (bytes and sha256 there): by id, or the newest valid (None)."""
    from db.errors import StoreError

    row = store.policies.get(policy)
    if row is None:
        raise StoreError("no policy in the store yet: run `hopper train`" if policy is None else f"no policy with id {policy}")
    return load_checkpoint(row.checkpoint, row.sha256, policy_id=row.id)
