"""A throwaway Postgres cluster (initdb + pg_ctl on a free port, in a temporary folder, removed
afterwards), for machines where no server runs and for tests that must restart a server without
touching the shared one."""

from __future__ import annotations

import contextlib
import glob
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path

HOW_TO_GET = ("install the PostgreSQL server (Debian: apt-get install postgresql) or point HOPPER_TEST_POSTGRES "
              "at a server (postgresql://USER@HOST:PORT/DB)")


def find_binaries() -> Path | None:
    """The folder holding initdb and pg_ctl (PATH first, then Debian's /usr/lib/postgresql/*/bin)."""
    initdb = shutil.which("initdb")
    if initdb and shutil.which("pg_ctl"):
        return Path(initdb).resolve().parent  # /usr/local/bin may hold only links to some of them
    for folder in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True):
        if os.path.exists(os.path.join(folder, "initdb")) and os.path.exists(os.path.join(folder, "pg_ctl")):
            return Path(folder)
    return None


class NoPostgres(RuntimeError):
    """No server answers and none can be started: the message says how to get one."""


def reachable(url: str) -> bool:
    import psycopg

    try:
        psycopg.connect(url, connect_timeout=3).close()
        return True
    except psycopg.OperationalError:
        return False


@contextlib.contextmanager
def postgres_for_tests(url: str, *, explicit: bool, binaries=None):
    """The admin URL of a server for the tests: `url` when it answers; else, unless that URL was
    asked for explicitly, a throwaway cluster for as long as the block runs (binaries() finds
    initdb/pg_ctl; find_binaries by default). Raises NoPostgres when neither works."""
    if reachable(url):
        yield url
        return
    if explicit or (binaries or find_binaries)() is None:
        raise NoPostgres(f"no Postgres server at {url} and no way to start one: {HOW_TO_GET}")
    with ThrowawayPostgres() as pg:
        yield pg.admin_url


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ThrowawayPostgres:
    """`with ThrowawayPostgres() as pg:` a server on 127.0.0.1:pg.port with a `test` database, trust auth."""

    def __init__(self):
        self.bin = find_binaries()
        if self.bin is None:
            raise RuntimeError(f"no Postgres binaries (initdb, pg_ctl) on this machine: {HOW_TO_GET}")
        self.port = free_port()
        self.folder = Path(tempfile.mkdtemp(prefix="hopper-pg-"))
        self.data = self.folder / "data"
        # initdb refuses to run as root: run the server as the postgres user then
        self._as = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        if self._as:
            shutil.chown(self.folder, "postgres")

    def _run(self, *args: str, check: bool = True) -> subprocess.CompletedProcess:
        return subprocess.run([*self._as, *args], capture_output=True, text=True, check=check, timeout=120)

    @property
    def admin_url(self) -> str:
        return f"postgresql://postgres@127.0.0.1:{self.port}/test"

    def url(self, database: str = "test") -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{database}"

    def start(self) -> "ThrowawayPostgres":
        self._run(str(self.bin / "initdb"), "-D", str(self.data), "-U", "postgres", "--auth=trust", "-E", "UTF8")
        self._ctl("start")
        import psycopg

        with psycopg.connect(f"postgresql://postgres@127.0.0.1:{self.port}/postgres", autocommit=True) as conn:
            conn.execute("CREATE DATABASE test")
        return self

    def _ctl(self, action: str, *extra: str) -> None:
        opts = f"-p {self.port} -k {self.folder} -c listen_addresses=127.0.0.1 -c fsync=off"
        self._run(str(self.bin / "pg_ctl"), "-D", str(self.data), "-o", opts, "-l", str(self.folder / "log"),
                  "-w", "-t", "60", action, *extra)

    def restart(self) -> None:
        """Stop the server (fast: its connections are cut) and start it again."""
        self._ctl("restart", "-m", "fast")

    def stop(self) -> None:
        if self.data.exists():
            self._run(str(self.bin / "pg_ctl"), "-D", str(self.data), "-w", "-m", "immediate", "stop", check=False)
        shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> "ThrowawayPostgres":
        try:
            return self.start()
        except BaseException:
            self.stop()
            raise

    def __exit__(self, *exc) -> None:
        self.stop()


def wait_until_ready(url: str, timeout: float = 30.0) -> bool:
    import psycopg

    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            psycopg.connect(url, connect_timeout=2).close()
            return True
        except psycopg.OperationalError:
            time.sleep(0.2)
    return False
