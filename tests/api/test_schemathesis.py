"""Schemathesis against the app's own OpenAPI document: seeded, a few hundred examples per operation,
every route. No response is a 5xx, and every response (status, content type, body) matches the
document, error bodies included ({"detail": ...})."""

import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, settings

from schemathesis.specs.openapi.checks import positive_data_acceptance

from service.api.app import create_app
from service.settings import Settings

EXAMPLES = 200
_FOLDER = Path(tempfile.mkdtemp(prefix="hopper-schemathesis-"))
_URL = f"sqlite:///{_FOLDER / 'h.db'}"
# The schema is read from the app itself (its lifespan migrates the database); the table and a
# policy are stored before the first case runs, so plans are planned, not refused.
# Executions run at most 5 trials here (the schema allows 1000: one such run on the reference plant
# takes half a minute, and is refused with 422 naming HOPPER_MAX_EXECUTION_TRIALS).
schema = schemathesis.openapi.from_asgi(
    "/openapi.json", create_app(Settings(database_url=_URL, checkpoint_dir=str(_FOLDER / "ck"), run_jobs=False,
                                         max_execution_trials=5)))


@pytest.fixture(scope="module", autouse=True)
def a_table_and_a_policy():
    from db.store import Store
    from tests.api.conftest import PLAN_CONFIG
    from tests.helpers import store_paper_table
    from workers.train import train_policy

    store = Store(_URL)
    store_paper_table(store)
    train_policy(store, config=PLAN_CONFIG, checkpoint_dir=_FOLDER / "ck")
    store.close()
    yield
    shutil.rmtree(_FOLDER, ignore_errors=True)


@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck), phases=[Phase.explicit, Phase.generate])
def test_every_operation_conforms(case):
    # Every check but positive_data_acceptance: a request can be well-formed and still be refused
    # with 422 for what only the server knows (no limit cycle through a fixed point, a job larger
    # than HOPPER_MAX_JOB_SOLVES), and that answer is right.
    case.call_and_validate(excluded_checks=[positive_data_acceptance])
