"""Schemathesis against the app's own OpenAPI document, on SQLite (Postgres: test_schemathesis_postgres.py;
what both share: fuzzing.py): seeded, every route. No response is a 5xx, and every response (status, content
type, body) matches the document, error bodies included ({"detail": ...}). Cases are positive and negative
(schema-invalid requests must be refused); a request the document calls valid must be accepted (no 422) on
every operation whose rules the schema states in full; a stateful run chains operations through the links
inferred from the document (a plan made, then read, drawn and executed). Examples per operation: fuzzing.py."""

from __future__ import annotations

import pytest
from hypothesis import settings

from tests.service.api.fuzzing import (_FOLDER, _SETTINGS, PLAN, PLAN_EXAMPLES, SQLITE_EXAMPLES, STATED_ELSEWHERE,
                                       StatefulAPI, _app_on, check, on_sqlite, schema)

__all__ = ["on_sqlite"]  # a fixture, used by name
pytestmark = pytest.mark.slow  # minutes: started early, beside the other long files (tests/conftest.py)


@schema.exclude(**PLAN).parametrize()
@settings(max_examples=SQLITE_EXAMPLES, **_SETTINGS)
def test_every_operation_conforms_on_sqlite(case, on_sqlite):
    check(case)


@schema.include(**PLAN).parametrize()
@settings(max_examples=PLAN_EXAMPLES["sqlite"], **_SETTINGS)
def test_planning_conforms_on_sqlite(case, on_sqlite):
    check(case)


def test_every_stated_exception_is_an_operation():
    labels = {op.ok().label for op in schema.get_all_operations()}
    assert set(STATED_ELSEWHERE) <= labels


def test_the_document_states_bounds_in_json_schema_words():
    # pydantic writes a bound stacked on a validated type as "ge"/"le" keys, which no JSON Schema tool
    # reads (the fuzzer then calls valid what the server refuses): every bound must be minimum/maximum
    doc = _app_on("sqlite://", _FOLDER).openapi()
    found = []

    def walk(o, where):
        if isinstance(o, dict):
            found.extend(f"{where}: {k}" for k in ("ge", "le", "gt", "lt", "multiple_of") if k in o)
            for k, v in o.items():
                walk(v, f"{where}/{k}")
        elif isinstance(o, list):
            for i, v in enumerate(o):
                walk(v, f"{where}[{i}]")

    walk(doc, "")
    assert found == []
    for member in ("RRTPlanRequest", "SSTPlanRequest"):  # the plan body: a union on `planner` of these
        body = doc["components"]["schemas"][member]["properties"]
        assert body["policy_id"]["anyOf"][0]["minimum"] == 1 and body["seed"]["maximum"] == 2**53 - 1
    assert [op.get("operationId") for p in doc["paths"].values() for op in p.values()].count(None) == 0


def test_operations_chained_through_their_links_on_sqlite(on_sqlite):
    StatefulAPI.run(settings=settings(max_examples=60, stateful_step_count=6, **_SETTINGS))
