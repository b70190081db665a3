"""Shared fixtures: the paper's reference tables (shared/reference beside the repo), the stores, Ray."""

from __future__ import annotations

import contextlib
import os
import secrets
import tempfile
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------------- Ray's machine-wide state
# Every Ray process the tests start (the session's cluster, `ray start` nodes, `hopper` subprocesses)
# inherits these: a temp dir of the session's own (Ray's sessions, and its "current cluster" address
# file, RAY_TMPDIR/ray/ray_current_cluster, instead of /tmp/ray's) and a token of its own (instead of
# the user's ~/.ray/auth_token). Set at import, before anything imports or starts Ray.
RAY_TEST_DIR = Path(tempfile.mkdtemp(prefix="hopper-ray-"))
os.environ["RAY_TMPDIR"] = str(RAY_TEST_DIR)
os.environ["RAY_AUTH_MODE"] = "token"
os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
#: The address file a bare `ray.init()` of a test would follow.
RAY_ADDRESS_FILE = RAY_TEST_DIR / "ray" / "ray_current_cluster"
#: workers.testhold's hook (the tasks of a fixed point or trial held while this file names it): tests.helpers.ChunkHold
os.environ["HOPPER_TEST_HOLD_CHUNKS"] = str(RAY_TEST_DIR / "hold-chunks")
#: The in-process test client (TestClient, schemathesis) sends Host: testserver, which a served API
#: does not answer by default; the tests' apps, and the `hopper` subprocesses they start, do.
os.environ["HOPPER_ALLOWED_HOSTS"] = "localhost,127.0.0.1,testserver"
SHARED_REFERENCE = Path(os.environ.get("HOPPER_SHARED_REFERENCE", REPO.parent / "shared" / "reference"))


#: SHA-256 of the paper authors' tables as converted in shared/reference (its README): the independent
#: truth. The package ships verbatim copies (workers/reference_data/) for machines without shared/;
#: either way the bytes the tests read are checked against these digests.
REFERENCE_SHA256 = {
    "paper_table.csv": "9611b50c032576dd56c73a28630e35274d88a253258704e87045b622358f8049",
    "paper_limit_cycles.csv": "2bf49a992f590313bcab49f305185460b2dbec8b4528d5d629dd41e9238df6e2",
    "paper_policy_test_7_1.3.csv": "3394844d143584d72a59cb4487f9706ad36c95afb7c40cdf7c24aed940833765",
}


def sha256_of(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def reference_path(name: str) -> Path:
    """The reference table the tests read: shared/reference's where it is present, else the package's
    copy; either way its bytes are the recorded digest's (a changed copy fails, never passes)."""
    from workers.reference_data import DATA_DIR

    path = SHARED_REFERENCE / name if (SHARED_REFERENCE / name).exists() else DATA_DIR / name
    assert sha256_of(path) == REFERENCE_SHA256[name], f"{path} is not the authors' table (sha256 differs)"
    return path


def reference_source() -> str:
    """One line for the test report: which reference the session compares with."""
    if all((SHARED_REFERENCE / n).exists() for n in REFERENCE_SHA256):
        return f"reference data: {SHARED_REFERENCE} (sha256 recorded in tests/conftest.py)"
    return ("reference data: the package's copy, workers/reference_data/ (no shared/reference beside the repo; "
            "its sha256 checked against tests/conftest.py's)")


def pytest_report_header(config):
    return reference_source()


def pytest_configure(config):
    if not hasattr(config, "workerinput"):  # once, in the process that starts the xdist workers (or the only one)
        from workers.kernels import compile_kernels

        compile_kernels()


def pytest_addoption(parser):
    parser.addoption("--heavy", action="store_true",
                     help="also run the tests of tests/heavy.py (make test-heavy); make test leaves them out")


def _leave_out_heavy(config, items) -> None:
    """The tests of tests/heavy.py are marked heavy and, unless --heavy (or a -m naming heavy) asks for them,
    deselected: CI's `make test` has 25 minutes on a 2-core machine, and each of these repeats at minutes' cost
    what a cheaper test in the suite checks (tests/heavy.py says which)."""
    from tests.heavy import is_heavy

    heavy = {item.nodeid for item in items if is_heavy(item)}
    for item in items:
        if item.nodeid in heavy:
            item.add_marker(pytest.mark.heavy)
    if config.getoption("heavy") or "heavy" in (config.option.markexpr or ""):
        return
    if heavy:
        config.hook.pytest_deselected(items=[item for item in items if item.nodeid in heavy])
        items[:] = [item for item in items if item.nodeid not in heavy]


def pytest_collection_modifyitems(config, items):
    """The files with end-to-end tests (marked slow: Ray jobs, servers, browsers) first, each file's tests in
    their order: xdist (--dist loadfile) hands files out in this order as its processes come free, so the long
    files start early and the many short ones fill the end, instead of a long file collected last (tests/workers/)
    running alone while the other process idles."""
    for item in items:  # schemathesis names each operation's item but gives it its test's node id: xdist would run one
        if getattr(item, "operation_label", None) and not item.nodeid.endswith("]"):
            item._id = item.parent.id.child(item.name)  # pytest 9 builds it from originalname, the bare function
    seen: dict[str, int] = {}
    for item in items:
        seen[item.nodeid] = seen.get(item.nodeid, 0) + 1
    shared = sorted(n for n, k in seen.items() if k > 1)
    if shared:  # xdist schedules by node id: items sharing one would run once, and the run would look complete
        raise pytest.UsageError(f"{len(shared)} node ids are shared by several collected items, e.g. {shared[0]}")
    _leave_out_heavy(config, items)
    slow = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=lambda item: item.path not in slow)  # stable: files stay whole and in order within each group


#: The tests that reported an outcome (in the process that prints the summary: xdist forwards its workers' reports),
#: and the node ids xdist's workers collected.
_REPORTED: set[str] = set()
_COLLECTED: set[str] = set()


def pytest_runtest_logreport(report):
    if report.when == "call" or report.outcome != "passed":  # a call, or a setup that failed or skipped
        _REPORTED.add(report.nodeid)


def pytest_xdist_node_collection_finished(node, ids):
    _COLLECTED.update(ids)


def pytest_sessionfinish(session, exitstatus):
    """A run that ends with tests that never reported fails: a full CI run once printed "819 passed" and exit 0 with
    885 collected. Counted by node id (unique: pytest_collection_modifyitems refuses a shared one), as xdist's
    workers collected them."""
    config = session.config
    selected = config.option.keyword or config.option.markexpr or getattr(config.option, "lf", False)
    if hasattr(config, "workerinput") or config.option.collectonly or exitstatus != 0 or selected:
        return
    expected = len(_COLLECTED) if _COLLECTED else session.testscollected
    missing = expected - len(_REPORTED & _COLLECTED if _COLLECTED else _REPORTED)
    if missing > 0:
        config.get_terminal_writer().line(
            f"{missing} of the {expected} tests collected reported no outcome: the run stopped early", red=True)
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def _load(name: str) -> dict[str, np.ndarray]:
    import csv

    with open(reference_path(name), newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


@pytest.fixture(scope="session")
def paper_table() -> dict[str, np.ndarray]:
    return _load("paper_table.csv")


@pytest.fixture(scope="session")
def paper_limit_cycles() -> dict[str, np.ndarray]:
    return _load("paper_limit_cycles.csv")


@pytest.fixture(scope="session")
def paper_policy_test() -> dict[str, np.ndarray]:
    return _load("paper_policy_test_7_1.3.csv")


# --------------------------------------------------------------------------- stores
#: The Postgres server the tests use: HOPPER_TEST_POSTGRES, else the machine's on 127.0.0.1:5432;
#: where none runs but the binaries are installed, a throwaway cluster for the session.
PG_ADMIN_URL = os.environ.get("HOPPER_TEST_POSTGRES", "postgresql://postgres@127.0.0.1:5432/test")


@pytest.fixture(scope="session")
def pg_server():
    """The admin URL of a reachable Postgres server (CI must run these: no server is a failure, not a skip)."""
    from tests.pgcluster import NoPostgres, postgres_for_tests

    why = None
    try:
        with postgres_for_tests(PG_ADMIN_URL, explicit="HOPPER_TEST_POSTGRES" in os.environ) as url:
            yield url
    except NoPostgres as e:
        why = str(e)
    if why:  # outside the handler, so pytest prints the one line once
        pytest.fail(why, pytrace=False)


def _pg_admin(url: str):
    import psycopg

    return psycopg.connect(url, autocommit=True, connect_timeout=5)


@contextlib.contextmanager
def fresh_pg_database(pg_server: str):
    """A fresh, empty Postgres database on that server (dropped afterwards), as a SQLAlchemy URL."""
    import uuid

    name = f"hopper_test_{os.getpid()}_{uuid.uuid4().hex[:10]}"
    with _pg_admin(pg_server) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    base = pg_server.rsplit("/", 1)[0].replace("postgresql://", "postgresql+psycopg://", 1)
    try:
        yield f"{base}/{name}"
    finally:
        with _pg_admin(pg_server) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@pytest.fixture
def pg_database(pg_server):
    """A fresh, empty Postgres database for one test (so runs and tests cannot collide)."""
    with fresh_pg_database(pg_server) as url:
        yield url


@pytest.fixture(params=["sqlite", "postgres"])
def db_url(request, tmp_path):
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'hopper.db'}"
    return request.getfixturevalue("pg_database")


@pytest.fixture
def store(db_url):
    from db.store import Store

    s = Store(db_url)
    s.migrate()
    yield s
    s.close()


# --------------------------------------------------------------------------- Ray
@pytest.fixture(scope="session")
def ray_cluster():
    """One local Ray cluster for the whole session (starting one costs ~4 s); shut down at the end."""
    import ray

    from workers.raycluster import ensure_ray, stop_ray

    # a private cluster (on loopback, with the session's token, in its temp dir), whatever else runs here
    ensure_ray(num_cpus=2)
    yield ray.get_runtime_context().gcs_address
    stop_ray()


def pytest_unconfigure(config):
    import shutil

    shutil.rmtree(RAY_TEST_DIR, ignore_errors=True)  # the session's Ray temp dir, its clusters all stopped


# --------------------------------------------------------------------------- fitting, once per input
_FITS: dict = {}


def _fit_key(data, config) -> str:
    import hashlib

    h = hashlib.sha256()
    for a in (data.x_i, data.x_k, data.u, data.x_next):
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(repr((data.bounds, data.lyapunov, data.params, sorted(config.as_dict().items()))).encode())
    return h.hexdigest()


@pytest.fixture(autouse=True)
def _fit_each_input_once(monkeypatch):
    """workers.train.fit_policy, called in this process (train_policy, the `trained` fixtures), fits each
    (rows, config) once per session and hands later callers a copy: fitting is deterministic (torch's
    deterministic algorithms, seeded members; tests/workers/test_policy.py checks it, calling the real
    function by its own name), so a copy is the policy the call would fit. It was most of the suite's time.
    The validation points are train_policy's, after the fit: the fit is called without them, so configurations
    that differ only there (tests.helpers.quick_policy and the API's PLAN_CONFIG) share one fit by construction."""
    import copy
    import dataclasses

    import workers.train as train

    real = train.fit_policy

    def fit_once(data, config):
        config = dataclasses.replace(config, validation_points=())
        key = _fit_key(data, config)
        if key not in _FITS:
            _FITS[key] = real(data, config)
        return copy.deepcopy(_FITS[key])

    monkeypatch.setattr(train, "fit_policy", fit_once)
