"""Where the Ray tasks run: a cluster joined by address, or a private local one started here.

Without an address this never joins whatever runs on the machine (`ray.init()` alone would
follow /tmp/ray/ray_current_cluster, even a dead cluster's, and then refuse num_cpus), and the
cluster it starts listens on 127.0.0.1 only, with token authentication: nobody else on the network
can reach it, and nobody on the machine without the token can join it.
"""

from __future__ import annotations

import ctypes
import logging
import os
import re
import signal
import threading
import time
from contextlib import contextmanager

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


#: Ray's own switch for a single-machine cluster (meant for macOS and Windows): with it off, Ray takes
#: 127.0.0.1 as the node's address and its gRPC servers (GCS, raylet, workers) listen on loopback only.
#: It is read when `ray` is imported and by each process Ray starts, so it is set in both places.
_SINGLE_MACHINE = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _on_loopback(address: str) -> bool:
    host = address.split("://")[-1].rsplit(":", 1)[0].strip("[]")
    return host in ("127.0.0.1", "localhost", "::1")


def _token_auth() -> None:
    """Token authentication, stated explicitly (Ray >= 2.61 has it on by default for every cluster): a
    private cluster generates its token (~/.ray/auth_token, mode 600); a joined cluster's token comes
    from RAY_AUTH_TOKEN or that file."""
    os.environ.setdefault("RAY_AUTH_MODE", "token")


def ensure_ray(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Join the cluster at `address`, or start a private local one with num_cpus CPUs (default:
    all), reachable on 127.0.0.1 only. Returns True when this call started or joined Ray (the
    caller shuts it down after)."""
    _token_auth()
    # A private cluster, or one joined on loopback (a private cluster of another process here): Ray would
    # otherwise take the machine's IP for 127.0.0.1 and look for the cluster where it does not listen.
    single_machine = not address or _on_loopback(address)
    if single_machine:
        os.environ[_SINGLE_MACHINE] = "0"  # before `import ray`, and for the processes it starts
    elif os.environ.get(_SINGLE_MACHINE) == "0":
        del os.environ[_SINGLE_MACHINE]  # left by an earlier private cluster of this process
    import ray
    from ray._private import ray_constants

    if ray.is_initialized():
        return False
    ray_constants.ENABLE_RAY_CLUSTER = not single_machine and not ray_constants.IS_WINDOWS_OR_OSX
    common = dict(include_dashboard=False, logging_level=logging.WARNING, log_to_driver=False)
    with _own_sigterm():
        if address:
            ray.init(address=address, **common)
        else:
            ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1, **common)
    return True


def stop_ray() -> None:
    """ray.shutdown(), then end the node agents of a cluster this process started that outlive it. Ray gives its
    raylet 1 s to exit on SIGTERM before a SIGKILL; on a busy machine it takes longer, and its two agents
    (DashboardAgent, RuntimeEnvAgent), seeing it die "unexpectedly", then wait for ever to report that to the GCS
    that was stopped next (found with `hopper runner`: both were left running after it stopped)."""
    import ray

    agents = _agents_of_own_raylet()
    ray.shutdown()
    deadline = time.monotonic() + 3.0  # the pipe to the raylet tells them at once; a report that succeeds is quick
    while agents and time.monotonic() < deadline:
        agents = {p for p in agents if _running(p)}
        time.sleep(0.1)
    for pid in agents:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


def _agents_of_own_raylet() -> set[int]:
    """The pids of the child processes of the raylet this process started (none when it joined a cluster)."""
    try:
        from ray._private import ray_constants, worker

        node = worker._global_node
        if node is None or ray_constants.PROCESS_TYPE_RAYLET not in node.all_processes:
            return set()
        raylet = node.all_processes[ray_constants.PROCESS_TYPE_RAYLET][0].process.pid
    except (ImportError, AttributeError, IndexError, KeyError):
        return set()
    found = set()
    for d in os.listdir("/proc") if os.path.isdir("/proc") else ():
        if d.isdigit() and (_stat(int(d)) or ("", 0))[1] == raylet:
            try:
                with open(f"/proc/{d}/cmdline", "rb") as c:
                    if c.read().startswith((b"ray::DashboardAgent", b"ray::RuntimeEnvAgent")):
                        found.add(int(d))
            except OSError:
                pass
    return found


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process from /proc/PID/stat; None when it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state, ppid = f.read().rsplit(")", 1)[1].split()[:2]
        return state, int(ppid)
    except (OSError, IndexError, ValueError):
        return None


def _running(pid: int) -> bool:
    stat = _stat(pid)
    return stat is not None and stat[0] != "Z"


@contextmanager
def _own_sigterm():
    """Keep the process's SIGTERM handler through ray.init. Ray's core worker installs absl's failure handler
    over SIGTERM at the C level, so a SIGTERM then dumped a stack and aborted (exit 134) where the process's
    own handler should have run: found with `hopper runner`, whose hand-back on SIGTERM never ran and whose
    cluster was left behind. From the main thread, Python's handler (Ray's own exit) is armed again; from
    another (a runner's thread, where Python cannot set handlers) the C-level handler is put back as it was."""
    main = threading.current_thread() is threading.main_thread()
    saved = None if main else _sigaction(signal.SIGTERM)
    try:
        yield
    finally:
        if main:
            handler = signal.getsignal(signal.SIGTERM)
            if handler is not None:  # (None: set outside Python; leave it)
                signal.signal(signal.SIGTERM, handler)
        elif saved is not None:
            _sigaction(signal.SIGTERM, saved)


def _sigaction(sig: int, new=None):
    """The C library's sigaction: the handler now, as an opaque struct (new None), or `new` put back.
    None where there is no such call."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if new is not None:
            libc.sigaction(sig, new, None)
            return new
        buf = ctypes.create_string_buffer(512)  # struct sigaction is 152 bytes on x86-64 glibc
        return buf if libc.sigaction(sig, None, buf) == 0 else None
    except (OSError, AttributeError):
        return None


def plain_error(exc: BaseException, limit: int = 2000) -> str:
    """One readable line for a job row: no ANSI colours, no traceback, the cause of a Ray task error."""
    cause = getattr(exc, "cause", None)  # ray.exceptions.RayTaskError carries the task's exception
    if isinstance(cause, BaseException) and cause is not exc:
        exc = cause
    text = _ANSI.sub("", str(exc)).strip()
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if "Traceback (most recent call last)" in text:
        # a traceback in the text ends with the exception itself: keep that line
        line = next((ln for ln in reversed(lines) if not ln.startswith(("File ", "Traceback", "^"))), "")
    else:  # a database error's first line is the error; SQL, parameters and a link follow
        line = lines[0] if lines else ""
    message = f"{exc.__class__.__name__}: {line}" if line else exc.__class__.__name__
    return message[:limit]
