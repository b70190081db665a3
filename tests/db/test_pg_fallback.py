"""`make test` where no Postgres server answers: with the binaries installed the tests get a
throwaway cluster (started, used, removed); without them, or when HOPPER_TEST_POSTGRES names a
server that does not answer, the Postgres tests fail with one line saying how to get one."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from db.store import Store
from db.records import JobKind
from tests.pgcluster import HOW_TO_GET, NoPostgres, find_binaries, free_port, postgres_for_tests, reachable

REPO = Path(__file__).resolve().parents[2]


def _nobody_listens() -> str:
    return f"postgresql://postgres@127.0.0.1:{free_port()}/test"


@pytest.mark.slow
@pytest.mark.skipif(find_binaries() is None, reason="needs initdb/pg_ctl (the fallback under test starts them)")
def test_no_server_but_binaries_gives_a_throwaway_cluster_removed_afterwards():
    dead = _nobody_listens()
    before = set(Path("/tmp").glob("hopper-pg-*"))  # a session's own throwaway cluster may be among them
    with postgres_for_tests(dead, explicit=False) as admin:
        assert admin != dead and reachable(admin)
        store = Store(admin.replace("postgresql://", "postgresql+psycopg://", 1))
        store.migrate()
        job = store.jobs.create(kind=JobKind.OPTIMISE, parameters={"grid": [1, 1]}, n_total=1)
        assert store.jobs.get(job.id).parameters == {"grid": [1, 1]}  # a real round trip
        store.close()
        folders = [p for p in set(Path("/tmp").glob("hopper-pg-*")) - before if (p / "data").exists()]
        assert len(folders) == 1  # this test's cluster, and only it
    assert not reachable(admin)  # stopped
    assert not any((p / "data").exists() for p in folders)  # and its folder removed


def test_no_server_and_no_binaries_says_how_to_get_one():
    with pytest.raises(NoPostgres, match="no way to start one") as e:
        with postgres_for_tests(_nobody_listens(), explicit=False, binaries=lambda: None):
            pass
    assert HOW_TO_GET in str(e.value)


def test_an_explicit_server_that_does_not_answer_is_not_replaced():
    dead = _nobody_listens()
    with pytest.raises(NoPostgres, match=dead.replace(".", r"\.")):
        with postgres_for_tests(dead, explicit=True):
            pass


def test_the_postgres_tests_fail_with_one_line_not_a_traceback(tmp_path):
    # A Postgres test in a pytest of its own, pointed at a port nobody listens on.
    (tmp_path / "test_uses_pg.py").write_text(textwrap.dedent("""
        def test_needs_postgres(pg_server):
            pass
    """))
    env = {**os.environ, "HOPPER_TEST_POSTGRES": _nobody_listens(), "PYTHONPATH": str(REPO)}
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(REPO),
                          "--confcutdir", str(REPO), "-c", str(REPO / "pyproject.toml"), "-p", "tests.conftest",
                          str(tmp_path / "test_uses_pg.py")], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 1, out.stdout + out.stderr
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("no Postgres server at")]
    assert len(lines) == 1 and HOW_TO_GET in lines[0]
    assert "Traceback" not in out.stdout and "psycopg" not in out.stdout
