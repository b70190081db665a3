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
        param = re.search(r"\[(.*)\]$", name)
        if param:  # a store's variant: the test takes db_url (or a store), or its parametrize names the id
            ids = param.group(1)
            assert ids in ("sqlite", "postgres") or all(p in source for p in ids.split("-")), nodeid
        assert re.match(r"\d+ s: ", why) and len(why) > 20, nodeid  # its cost here, then what stays in make test
