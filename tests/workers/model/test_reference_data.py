"""The package's copy of the paper data is byte-identical to shared/reference."""

import pytest

from tests.conftest import SHARED_REFERENCE
from workers.reference_data import DATA_DIR, PAPER_FIXED_POINTS, load_table


@pytest.mark.parametrize("name", ["paper_table.csv", "paper_limit_cycles.csv", "paper_policy_test_7_1.3.csv"])
def test_vendored_copy_is_identical(name):
    if not (SHARED_REFERENCE / name).exists():
        pytest.skip(f"{SHARED_REFERENCE} not present on this machine")
    assert (DATA_DIR / name).read_bytes() == (SHARED_REFERENCE / name).read_bytes()


def test_paper_fixed_points_match_the_table():
    t = load_table("paper_table.csv")
    assert sorted(set(zip(t["fixed_xdot"], t["fixed_y"]))) == sorted(PAPER_FIXED_POINTS)
