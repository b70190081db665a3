"""Schemathesis against the app's own OpenAPI document: seeded, every route, on both stores. No
response is a 5xx, and every response (status, content type, body) matches the document, error
bodies included ({"detail": ...}).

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
from schemathesis.specs.openapi.checks import positive_data_acceptance

from service.api.app import create_app
from service.settings import Settings

SQLITE_EXAMPLES = 200
POSTGRES_EXAMPLES = 50
_SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck),
                 phases=[Phase.explicit, Phase.generate])


def _app_on(url: str, folder: Path):
    # Executions run at most 5 trials here (the schema allows 1000: one such run on the reference
    # plant takes half a minute, and is refused with 422 naming HOPPER_MAX_EXECUTION_TRIALS).
    return create_app(Settings(database_url=url, checkpoint_dir=str(folder / "ck"), run_jobs=False,
                               max_execution_trials=5))


def _stock(url: str, folder: Path) -> None:
    """The paper's table and one policy, stored before the first case: plans are planned, not refused."""
    from db.store import Store
    from tests.api.conftest import PLAN_CONFIG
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


def _check(case, **transport) -> None:
    # Every check but positive_data_acceptance: a request can be well-formed and still be refused
    # with 422 for what only the server knows (no limit cycle through a fixed point, a job larger
    # than HOPPER_MAX_JOB_SOLVES), and that answer is right.
    case.call_and_validate(excluded_checks=[positive_data_acceptance], **transport)


@schema.parametrize()
@settings(max_examples=SQLITE_EXAMPLES, **_SETTINGS)
def test_every_operation_conforms_on_sqlite(case, on_sqlite):
    _check(case)


@schema.parametrize()
@settings(max_examples=POSTGRES_EXAMPLES, **_SETTINGS)
def test_every_operation_conforms_on_postgres(case, postgres_app):
    _check(case, app=postgres_app)
