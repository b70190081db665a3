"""Schemathesis against the app's own OpenAPI document: seeded, every route, on both stores. No
response is a 5xx, and every response (status, content type, body) matches the document, error
bodies included ({"detail": ...}). Cases are positive and negative (schema-invalid requests must be
refused); a request the document calls valid must be accepted (no 422) on every operation whose rules
the schema states in full; a stateful run chains operations through the links inferred from the
document (a plan made, then read, drawn and executed).

SQLite gets 200 examples per operation, Postgres 50: the cases are derandomized, so Postgres sees
the first 50 of SQLite's, and what differs between the two stores is the database's own limits
(integer range, text, NaN), which the first examples already reach (ids beyond 32 and 64 bits among them)."""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings
from schemathesis import GenerationMode
from schemathesis.specs.openapi.checks import positive_data_acceptance

from service.api.app import create_app
from service.settings import Settings

SQLITE_EXAMPLES = 200
POSTGRES_EXAMPLES = 50
_SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck),
                 phases=[Phase.explicit, Phase.generate])


def _app_on(url: str, folder: Path):
    # Executions run at most 5 trials here (the schema allows 1000: one such run on the reference
    # plant takes half a minute, and is refused with 422 naming HOPPER_MAX_EXECUTION_TRIALS); a
    # benchmark runs one plan (each run may plan for 10 s), else 422 naming HOPPER_MAX_BENCHMARK_RUNS.
    return create_app(Settings(database_url=url, checkpoint_dir=str(folder / "ck"), run_jobs=False,
                               max_execution_trials=5, max_benchmark_runs=1, plan_rate_limit="100000/minute"))


def _stock(url: str, folder: Path) -> None:
    """The paper's table and one policy, stored before the first case: plans are planned, not refused."""
    from db.store import Store
    from tests.service.api.conftest import PLAN_CONFIG
    from tests.helpers import store_paper_table
    from workers.train import train_policy

    store = Store(url)
    store.migrate()
    store_paper_table(store)
    train_policy(store, config=PLAN_CONFIG, checkpoint_dir=folder / "ck")
    store.close()


# The document is read from the app itself (it does not depend on the store behind it).
_FOLDER = Path(tempfile.mkdtemp(prefix="hopper-schemathesis-"))
atexit.register(shutil.rmtree, _FOLDER, ignore_errors=True)  # also when only the Postgres cases run
_SQLITE_URL = f"sqlite:///{_FOLDER / 'h.db'}"
schema = schemathesis.openapi.from_asgi("/openapi.json", _app_on(_SQLITE_URL, _FOLDER))


@pytest.fixture(scope="module")
def on_sqlite():
    _stock(_SQLITE_URL, _FOLDER)


@pytest.fixture(scope="module")
def postgres_app(pg_server, tmp_path_factory):
    from tests.conftest import fresh_pg_database

    folder = tmp_path_factory.mktemp("schemathesis-postgres")
    with fresh_pg_database(pg_server) as url:
        _stock(url, folder)
        yield _app_on(url, folder)


#: Operations whose 422 also answers a rule no JSON schema of a single parameter can state: each is
#: written in the operation's 422 description (or the body's), and positive_data_acceptance is off for
#: these only. Everywhere else a schema-valid request refused with 422 fails the test: a rule the server
#: enforces and the document does not state.
STATED_ELSEWHERE = {
    "POST /jobs/optimise": "some fixed point must be named, a limit cycle must pass through each, and the job "
                           "must fit HOPPER_MAX_JOB_SOLVES (the body's description)",
    "POST /jobs/funnels": "the states (fixed points x n) must fit HOPPER_MAX_JOB_SOLVES (the body's description)",
    "POST /plans/{plan_id}/executions": "the trials must fit this server's HOPPER_MAX_EXECUTION_TRIALS (5 here)",
    "POST /benchmarks": "the runs must fit this server's HOPPER_MAX_BENCHMARK_RUNS (1 here; the body's description)",
    "GET /samples": "RowsFilter.RULE, in the 422's description",
    "GET /samples.csv": "RowsFilter.RULE, in the 422's description",
    "GET /jobs/{job_id}/samples.csv": "RowsFilter.RULE, in the 422's description",
}
schema.config.generation.update(modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE])


def _check(case, **transport) -> None:
    excluded = [positive_data_acceptance] if case.operation.label in STATED_ELSEWHERE else []
    case.call_and_validate(excluded_checks=excluded, **transport)


@schema.parametrize()
@settings(max_examples=SQLITE_EXAMPLES, **_SETTINGS)
def test_every_operation_conforms_on_sqlite(case, on_sqlite):
    _check(case)


@schema.parametrize()
@settings(max_examples=POSTGRES_EXAMPLES, **_SETTINGS)
def test_every_operation_conforms_on_postgres(case, postgres_app):
    _check(case, app=postgres_app)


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


class StatefulAPI(schema.as_state_machine()):
    """The same checks as the operations' own tests, chained through the inferred links."""

    def validate_response(self, response, case, additional_checks=None, **kwargs):
        excluded = [positive_data_acceptance] if case.operation.label in STATED_ELSEWHERE else []
        case.validate_response(response, additional_checks=additional_checks, excluded_checks=excluded,
                               transport_kwargs=kwargs or None, recorder=self.recorder)


def test_operations_chained_through_their_links_on_sqlite(on_sqlite):
    StatefulAPI.run(settings=settings(max_examples=60, stateful_step_count=6, **_SETTINGS))
