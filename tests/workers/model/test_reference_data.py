"""The package's copy of the paper data is byte-identical to the authors' tables: shared/reference's
where it is present, and in any clone the SHA-256 digests recorded in tests/conftest.py."""

import pytest

from tests.conftest import REFERENCE_SHA256, SHARED_REFERENCE, reference_source, sha256_of
from workers.reference_data import DATA_DIR, PAPER_FIXED_POINTS, load_table


@pytest.mark.parametrize("name", sorted(REFERENCE_SHA256))
def test_vendored_copy_is_identical(name):
    assert sha256_of(DATA_DIR / name) == REFERENCE_SHA256[name]
    if (SHARED_REFERENCE / name).exists():
        assert sha256_of(SHARED_REFERENCE / name) == REFERENCE_SHA256[name]
    print(reference_source())


def test_paper_fixed_points_match_the_table():
    t = load_table("paper_table.csv")
    assert sorted(set(zip(t["fixed_xdot"], t["fixed_y"]))) == sorted(PAPER_FIXED_POINTS)
