"""Schemathesis on Postgres: test_schemathesis.py's operations against the app on the real server (what differs
between the stores is the database's own limits: integer range, text, NaN). Examples per operation: fuzzing.py."""

from __future__ import annotations

import pytest
from hypothesis import settings

from tests.service.api.fuzzing import _SETTINGS, PLAN, PLAN_EXAMPLES, POSTGRES_EXAMPLES, check, postgres_app, schema

__all__ = ["postgres_app"]  # a fixture, used by name
pytestmark = pytest.mark.slow  # minutes: started early, beside the other long files (tests/conftest.py)


@schema.exclude(**PLAN).parametrize()
@settings(max_examples=POSTGRES_EXAMPLES, **_SETTINGS)
def test_every_operation_conforms_on_postgres(case, postgres_app):
    check(case, app=postgres_app)


@schema.include(**PLAN).parametrize()
@settings(max_examples=PLAN_EXAMPLES["postgres"], **_SETTINGS)
def test_planning_conforms_on_postgres(case, postgres_app):
    check(case, app=postgres_app)
