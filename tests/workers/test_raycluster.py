"""Without an address, `hopper optimise --workers N` starts a private local Ray cluster: it never joins
whatever runs on the machine, nor follows a dead cluster's address file. With one, it joins."""

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from db.store import Store
from workers.raycluster import plain_error

ADDRESS_FILE = Path("/tmp/ray/ray_current_cluster")
HOPPER = os.path.join(os.path.dirname(sys.executable), "hopper")
RAY = os.path.join(os.path.dirname(sys.executable), "ray")


@pytest.fixture
def address_file():
    """The machine's Ray address file, restored afterwards."""
    saved = ADDRESS_FILE.read_bytes() if ADDRESS_FILE.exists() else None
    yield ADDRESS_FILE
    if saved is None:
        ADDRESS_FILE.unlink(missing_ok=True)
    else:
        ADDRESS_FILE.write_bytes(saved)


def _optimise(db: str, *extra: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "RAY_ADDRESS"}
    return subprocess.run([HOPPER, "optimise", "--fixed-point", "3,1.5", "--grid", "2x2", "--db", db, "--json", *extra],
                          capture_output=True, text=True, env=env, timeout=180)


def _workers(db: str) -> set[str]:
    s = Store(db)
    try:
        return {r.worker.split("/")[1] for r in s.samples.page(limit=100)}
    finally:
        s.close()


def test_a_stale_address_file_is_not_followed(address_file, tmp_path):
    address_file.parent.mkdir(parents=True, exist_ok=True)
    address_file.write_text("127.0.0.1:1")  # a cluster that died long ago
    db = f"sqlite:///{tmp_path / 'h.db'}"
    out = _optimise(db, "--workers", "2")
    assert out.returncode == 0, out.stderr
    assert len(_workers(db)) == 1


def _processes() -> dict[int, tuple[str, int]]:
    out = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                cmd = Path(f"/proc/{d}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
                ppid = int(Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[1])
                out[int(d)] = (cmd, ppid)
            except (OSError, ValueError, IndexError):
                pass
    return out


def _stop_cluster(session: str) -> None:
    """Kill one Ray cluster's processes (its session directory is in their command lines; the agents
    are the raylet's children). `ray stop` would kill every cluster on the machine, this session's too."""
    me = {os.getpid(), os.getppid()}
    procs = _processes()
    pids = {p for p, (cmd, _) in procs.items() if session in cmd} - me
    while True:
        kids = {p for p, (_, parent) in procs.items() if parent in pids} - pids - me
        if not kids:
            break
        pids |= kids
    for p in pids:
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.slow
def test_a_running_cluster_is_not_joined_unless_asked(address_file, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = subprocess.run([RAY, "start", "--head", f"--port={port}", "--num-cpus=1", "--include-dashboard=false",
                            "--disable-usage-stats"], capture_output=True, text=True, timeout=120)
    assert start.returncode == 0, start.stderr
    procs = _processes()
    gcs = next(cmd for cmd, _ in procs.values() if f"--gcs_server_port={port}" in cmd)
    session = next(a for a in gcs.split() if a.startswith("--session-name=")).split("=", 1)[1]
    head_node = next(a for a in gcs.split() if a.startswith("--node-id=")).split("=", 1)[1][:12]
    try:
        assert address_file.read_text().endswith(f":{port}")  # what a bare ray.init() would join
        db = f"sqlite:///{tmp_path / 'h.db'}"
        out = _optimise(db, "--workers", "2")
        assert out.returncode == 0, out.stderr  # joining would have refused num_cpus
        assert head_node not in _workers(db)
        joined = f"sqlite:///{tmp_path / 'j.db'}"
        out = _optimise(joined, "--ray-address", address_file.read_text().strip())
        assert out.returncode == 0, out.stderr
        assert _workers(joined) == {head_node}
    finally:
        _stop_cluster(session)
    deadline = time.time() + 10
    while time.time() < deadline and any(session in cmd for cmd, _ in _processes().values()):
        time.sleep(0.2)
    assert not any(session in cmd for cmd, _ in _processes().values())


def test_job_errors_are_plain_text():
    class Cause(ValueError):
        pass

    class RayTaskError(Exception):  # what Ray raises for a task's exception: coloured, with a traceback
        def __init__(self):
            super().__init__("\x1b[36mray::solve_chunk()\x1b[39m (pid=1, ip=10.0.0.1)\nTraceback (most recent call last):\n"
                             '  File "x.py", line 1\nValueError: bounds lo 3 > hi 1')
            self.cause = Cause("bounds lo 3 > hi 1")

    assert plain_error(RayTaskError()) == "Cause: bounds lo 3 > hi 1"
    assert plain_error(RuntimeError("\x1b[31mred\x1b[0m text")) == "RuntimeError: red text"
