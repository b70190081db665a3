"""Ray nodes started here as `ray start --block` processes (the multi-node and compose-stack tests):
each in a process group of its own and stopped exactly. Their Ray state (sessions, the "current
cluster" address file a head writes and a killed head leaves behind) stays in temp dirs of the test
session (RAY_TMPDIR, set in tests/conftest.py, and the head's --temp-dir): the machine's /tmp/ray
is never written."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

BIN = Path(sys.executable).parent

#: Waits until the cluster at argv[1] has argv[2] live nodes (a second node on a loaded machine joins
#: late: a job started before would put every chunk on the head).
NODES_ALIVE = r"""
import logging, sys, time
import ray
ray.init(address=sys.argv[1], logging_level=logging.ERROR, log_to_driver=False)
deadline = time.time() + 120
while len([n for n in ray.nodes() if n["Alive"]]) < int(sys.argv[2]) and time.time() < deadline:
    time.sleep(0.5)
print(len([n for n in ray.nodes() if n["Alive"]]))
"""


def node_ip() -> str:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # the address Ray itself would pick
        s.connect(("192.0.2.1", 9))  # (no packet is sent: connect on UDP only picks the route)
        return s.getsockname()[0]


def listening(ip: str, port: int, timeout: float = 60.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            socket.create_connection((ip, port), timeout=1).close()
            return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"nothing listens on {ip}:{port}")


def stop_group(proc: subprocess.Popen, timeout: float = 20) -> None:
    """A process group (one `ray start --block`, one hopper process): SIGTERM, then SIGKILL."""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@contextmanager
def ray_nodes(env: dict, head: list[str], workers: list[list[str]], port: int):
    """`ray` + head (its --port is `port`, a temp dir of its own is added), then each of workers (given
    --address); yields (address, [head, *worker processes]) once every node is alive."""
    assert os.environ.get("RAY_TMPDIR") and env.get("RAY_TMPDIR") == os.environ["RAY_TMPDIR"]  # (tests/conftest.py)
    folder = Path(tempfile.mkdtemp(prefix="hopper-ray-"))
    ip = node_ip()
    started = []
    try:
        started.append(subprocess.Popen([str(BIN / "ray"), *head, "--temp-dir", str(folder)], env=env,
                                        start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        listening(ip, port)
        for args in workers:
            started.append(subprocess.Popen([str(BIN / "ray"), *args, "--address", f"{ip}:{port}"], env=env,
                                            start_new_session=True, stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL))
        alive = subprocess.run([sys.executable, "-c", NODES_ALIVE, f"{ip}:{port}", str(1 + len(workers))], env=env,
                               capture_output=True, text=True, timeout=180)
        assert alive.stdout.strip() == str(1 + len(workers)), alive.stdout + alive.stderr[-2000:]
        yield f"{ip}:{port}", started
    finally:
        for p in reversed(started):
            # (a head's `ray start --block` had not exited 20 s after SIGTERM in any run timed: its group is
            # SIGKILLed after the wait either way, and nothing is asserted about how it stops)
            stop_group(p, timeout=5)
        shutil.rmtree(folder, ignore_errors=True)
