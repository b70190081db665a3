"""Shared fixtures: the paper's reference tables (shared/reference beside the repo)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_REFERENCE = Path(os.environ.get("HOPPER_SHARED_REFERENCE", REPO.parent / "shared" / "reference"))


def _load(name: str) -> dict[str, np.ndarray]:
    from workers.reference_data import DATA_DIR, load_table

    # The independent truth is shared/reference; the package ships a verbatim copy
    # (checked in tests/model/test_reference_data.py) for machines without shared/.
    path = SHARED_REFERENCE / name
    if path.exists():
        import csv

        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    assert (DATA_DIR / name).exists()
    return load_table(name)


@pytest.fixture(scope="session")
def paper_table() -> dict[str, np.ndarray]:
    return _load("paper_table.csv")


@pytest.fixture(scope="session")
def paper_limit_cycles() -> dict[str, np.ndarray]:
    return _load("paper_limit_cycles.csv")


@pytest.fixture(scope="session")
def paper_policy_test() -> dict[str, np.ndarray]:
    return _load("paper_policy_test_7_1.3.csv")
