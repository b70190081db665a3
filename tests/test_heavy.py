"""tests/heavy.py names tests that exist: a renamed test would otherwise leave the list and run again in make test
(or a stale entry would stand for nothing)."""

from __future__ import annotations

import re

from tests.conftest import REPO
from tests.heavy import HEAVY


def test_every_heavy_test_exists_and_says_what_covers_it():
    for nodeid, why in HEAVY.items():
        path, name = nodeid.split("::")
        function = re.sub(r"\[.*\]$", "", name)
        source = (REPO / path).read_text()
        assert re.search(rf"^(async )?def {function}\(", source, re.M), nodeid
        assert re.match(r"\d+ s( \(with its setup\))?: ", why) and len(why) > 20, nodeid  # its cost here, then what stays in make test


def test_the_postgres_variant_of_a_routes_test_is_heavy_and_the_stores_is_not():
    class Item:
        def __init__(self, nodeid, store):
            self.nodeid, self.callspec = nodeid, type("C", (), {"params": {"db_url": store}})()

    from tests.heavy import is_heavy

    assert is_heavy(Item("tests/service/api/routes/test_plan.py::test_x[postgres]", "postgres"))
    assert not is_heavy(Item("tests/service/api/routes/test_plan.py::test_x[sqlite]", "sqlite"))
    assert not is_heavy(Item("tests/db/test_store.py::test_x[postgres]", "postgres"))
    assert is_heavy(Item("tests/workers/test_fanout.py::test_x[postgres]", "postgres"))
    assert not is_heavy(Item("tests/service/api/test_limits.py::test_x[postgres]", "postgres"))
