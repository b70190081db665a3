"""Without an address, `hopper optimise --workers N` starts a private local Ray cluster: it never joins
whatever runs on the machine, nor follows a dead cluster's address file. With one, it joins."""

import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from db.store import Store
from tests.conftest import RAY_TEST_DIR, RAY_ADDRESS_FILE
from workers.raycluster import plain_error

HOPPER = os.path.join(os.path.dirname(sys.executable), "hopper")
RAY = os.path.join(os.path.dirname(sys.executable), "ray")


@pytest.fixture
def address_file():
    """The Ray address file a bare ray.init() of this test session would follow (in the session's own
    RAY_TMPDIR: tests/conftest.py), removed afterwards."""
    RAY_ADDRESS_FILE.unlink(missing_ok=True)
    yield RAY_ADDRESS_FILE
    RAY_ADDRESS_FILE.unlink(missing_ok=True)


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


PRIVATE_CLUSTER = r"""
import json, sys
import ray
from workers.raycluster import ensure_ray

ensure_ray(num_cpus=1)
ray.get(ray.remote(lambda: 1).remote())  # a worker process is up too
print(json.dumps({"gcs": ray.get_runtime_context().gcs_address}), flush=True)
sys.stdin.readline()  # hold the cluster until the test is done with it
ray.shutdown()
"""


def _listening(root: int) -> list[tuple[str, str]]:
    """(process name, local address) of every listening TCP socket of `root` and its descendants,
    read from /proc (no psutil here)."""
    parents = {pid: parent for pid, (_, parent) in _processes().items()}
    tree, grew = {root}, True
    while grew:
        new = {p for p, parent in parents.items() if parent in tree} - tree
        tree |= new
        grew = bool(new)
    owner = {}
    for pid in tree:
        try:
            name = Path(f"/proc/{pid}/comm").read_text().strip()
            for fd in os.listdir(f"/proc/{pid}/fd"):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith("socket:["):
                    owner[target[8:-1]] = name
        except OSError:
            pass
    out = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in owner:  # 0A: LISTEN
                raw = bytes.fromhex(f[1].split(":")[0])
                ip = socket.inet_ntop(socket.AF_INET if width == 8 else socket.AF_INET6,
                                      b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4)))
                out.append((owner[f[9]], ip))
    return out


JOIN = r"""
import sys, ray
from workers.raycluster import ensure_ray
try:
    ensure_ray(sys.argv[1])  # as `hopper optimise --ray-address` joins
    print("joined", ray.get(ray.remote(lambda: 41 + 1).remote()))
except Exception as exc:
    print("refused", type(exc).__name__, str(exc).replace("\n", " "))
"""


def test_the_private_cluster_listens_on_loopback_and_wants_its_token(tmp_path):
    import json

    # the cluster's own temp dir and home (its generated token lands in home/.ray/auth_token, not the user's)
    home = tmp_path / "home"
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env.update(HOME=str(home), RAY_TMPDIR=str(Path(tempfile.mkdtemp(prefix="p-", dir=RAY_TEST_DIR))))
    head = subprocess.Popen([sys.executable, "-c", PRIVATE_CLUSTER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    try:
        info = json.loads(head.stdout.readline())
        listening = _listening(head.pid)
        assert {"gcs_server", "raylet"} <= {n for n, _ in listening}, listening  # the servers were seen
        assert {ip for _, ip in listening} <= {"127.0.0.1", "::ffff:127.0.0.1", "::1"}, listening
        assert info["gcs"].startswith("127.0.0.1:")
        # a process of the same user without the token (another home, none in its environment) is refused
        stranger = {**env, "HOME": str(tmp_path / "stranger"), "RAY_AUTH_MODE": "token"}
        out = subprocess.run([sys.executable, "-c", JOIN, info["gcs"]], capture_output=True, text=True, env=stranger,
                             timeout=120)
        # refused for want of the token, not for another failure (a crash, an import error)
        assert out.stdout.startswith("refused AuthenticationError") and "has no token" in out.stdout, \
            out.stdout + out.stderr[-2000:]
        # and one with a token, not the cluster's, is refused by the cluster itself
        out = subprocess.run([sys.executable, "-c", JOIN, info["gcs"]], capture_output=True, text=True,
                             env={**stranger, "RAY_AUTH_TOKEN": secrets.token_hex(32)}, timeout=120)
        assert out.stdout.startswith("refused AuthenticationError") and "InvalidAuthToken" in out.stdout, \
            out.stdout + out.stderr[-2000:]
        # with the token the cluster generated (its home's .ray/auth_token), the same call joins: the check can fail
        token = (home / ".ray" / "auth_token").read_text().strip()
        out = subprocess.run([sys.executable, "-c", JOIN, info["gcs"]], capture_output=True, text=True,
                             env={**stranger, "RAY_AUTH_TOKEN": token}, timeout=120)
        assert out.stdout.strip() == "joined 42", out.stdout + out.stderr[-2000:]
    finally:
        head.communicate("\n", timeout=60)
