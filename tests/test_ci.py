"""What `make test` needs from the machine: a Postgres server, or the means to start one; without
either, the Postgres tests fail with one line saying how to get one."""

import os
import subprocess
import sys

from tests.conftest import REPO


def test_an_unreachable_postgres_is_one_line_saying_what_to_do():
    env = {**os.environ, "HOPPER_TEST_POSTGRES": "postgresql://postgres@127.0.0.1:1/test"}
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "tests/db/test_store.py::test_creating_a_store_opens_nothing_and_migration_is_explicit"],
                         capture_output=True, text=True, cwd=REPO, env=env, timeout=120)
    assert out.returncode != 0
    lines = [ln for ln in out.stdout.splitlines() if "no Postgres server at" in ln]
    assert lines and "install the PostgreSQL server (Debian: apt-get install postgresql)" in lines[0]
    assert "Traceback" not in out.stdout


def test_the_ci_script_parses_and_ends_in_make_test():
    # (a bad edit once left .ci/run unparseable: CI stopped before any test, with exit 2)
    script = REPO / ".ci" / "run"
    assert subprocess.run(["bash", "-n", str(script)], capture_output=True).returncode == 0
    lines = [ln for ln in script.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert lines[-1] == "make test" and any("apt-get install" in ln and "chromium" in ln for ln in lines)
