"""What the Schemathesis tests share (test_schemathesis.py: SQLite, the document's own checks and the stateful run;
test_schemathesis_postgres.py: Postgres; two files, so that the suite's two processes can take one each): the
document read from the app, the app on each store, its stock, and the checks.

Examples per operation: in `make test` SQLite gets 20, Postgres 6, and POST /plan (each case plans) 5 on SQLite (Postgres's: make test-heavy); `make fuzz` (HOPPER_FUZZ_FULL=1) runs 200 and 50 on every operation. The cases are
derandomized, so Postgres sees the first of SQLite's, and what differs between the two stores is the database's
own limits (integer range, text, NaN), which the first examples already reach (ids beyond 32 and 64 bits among them)."""

from __future__ import annotations

import atexit
import os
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

FULL = os.environ.get("HOPPER_FUZZ_FULL", "") not in ("", "0")
SQLITE_EXAMPLES = 200 if FULL else 20  # 60 and 12 before the slower Intel Xeon of 18 December 2026
POSTGRES_EXAMPLES = 50 if FULL else 6
#: POST /plan plans each case (up to its time budget, 250 ms here): the most expensive operation (272 s of the
#: 916 s of a full run here, both stores, before the budget was cut; 95 s and 89 s in CI at 50 and 20 cases; 67 s
#: and 69 s at 20 and 6 on the slower Intel Xeon of 18 December 2026), so fewer of its cases in `make test`. The
#: counts keep the fresh clone's CI within its 25 minutes (24.4 with 100/30).
PLAN_EXAMPLES = {"sqlite": 200 if FULL else 5, "postgres": 50 if FULL else 3}  # Postgres: make test-heavy
PLAN = dict(method="POST", path="/plan")
_SETTINGS = dict(deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck),
                 phases=[Phase.explicit, Phase.generate])


def _app_on(url: str, folder: Path):
    # Executions run at most 5 trials here (the schema allows 1000: one such run on the reference
    # plant takes half a minute, and is refused with 422 naming HOPPER_MAX_EXECUTION_TRIALS); a
    # benchmark runs one plan (each run may plan for 10 s), else 422 naming HOPPER_MAX_BENCHMARK_RUNS. A plan
    # (anonymous, as every case here) grows at most 100 nodes (HOPPER_ANONYMOUS_MAX_NODES; the cases asked for up
    # to 10 s each): it ends on its nodes, well inside its 2 s, so its answer does not depend on the machine's speed
    # (a plan cut by time answered differently between runs, and the stateful run's replays diverged).
    return create_app(Settings(database_url=url, checkpoint_dir=str(folder / "ck"), run_jobs=False,
                               max_execution_trials=5, max_benchmark_runs=1, plan_rate_limit="100000/minute",
                               anonymous_time_budget_ms=2000.0, anonymous_max_nodes=100))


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
    """The SQLite app's store stocked (the schema's own app is the SQLite one)."""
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
    "POST /plan": "start and goal must lie in the robot's planning box (plan_requests.STATE_RULE, in the 422's "
                  "description): the box is the robot's, which no schema of the field alone can state; with a "
                  "terrain, the start over its ground and the segments a terrain (plan_requests.TERRAIN_RULE)",
    "POST /control": "state and fixed_point must lie in the robot's planning box (control.STATE_RULE, in the 422's "
                     "description)",
    "POST /robots": "a robot's ranges must not be reversed, its lowest apex height not below its leg length, its name "
                    "not taken (service.usecases.robots.RULES, the body's description)",
    "GET /samples": "RowsFilter.RULE, in the 422's description",
    "GET /samples.csv": "RowsFilter.RULE, in the 422's description",
    "GET /jobs/{job_id}/samples.csv": "RowsFilter.RULE, in the 422's description",
    "POST /terrains": "the segments must form a terrain: ordered ends, finite, not overlapping (terrains.RULE, in the "
                      "422's description)",
}
schema.config.generation.update(modes=[GenerationMode.POSITIVE, GenerationMode.NEGATIVE])


def check(case, **transport) -> None:
    excluded = [positive_data_acceptance] if case.operation.label in STATED_ELSEWHERE else []
    case.call_and_validate(excluded_checks=excluded, **transport)


def _sqlite_copy(source: str, target: str) -> None:
    """The SQLite database file `source` copied onto `target` through SQLite's backup API (safe while the app holds
    connections to either: they see the copy)."""
    import sqlite3

    with sqlite3.connect(source) as src, sqlite3.connect(target) as dst:
        src.backup(dst)


_STOCKED = _FOLDER / "stocked.db"


class StatefulAPI(schema.as_state_machine()):
    """The same checks as the operations' own tests, chained through the inferred links; each scenario on the
    stocked store as it was (teardown copies it back)."""

    # Each scenario starts from the stocked store: hypothesis replays choice prefixes across scenarios, and a
    # response that depends on an earlier scenario (the paper's job deleted, a robot's name taken) made the same
    # prefix draw differently (FlakyStrategyDefinition, once the robots' and terrains' routes were in the document).
    def setup(self):
        if not _STOCKED.exists():
            _sqlite_copy(str(_FOLDER / "h.db"), str(_STOCKED))

    def teardown(self):
        _sqlite_copy(str(_STOCKED), str(_FOLDER / "h.db"))
        super().teardown()

    def validate_response(self, response, case, additional_checks=None, **kwargs):
        excluded = [positive_data_acceptance] if case.operation.label in STATED_ELSEWHERE else []
        case.validate_response(response, additional_checks=additional_checks, excluded_checks=excluded,
                               transport_kwargs=kwargs or None, recorder=self.recorder)
