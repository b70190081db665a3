"""Where the Ray tasks run: a cluster joined by address, or a private local one started here.

Without an address this never joins whatever runs on the machine (`ray.init()` alone would
follow /tmp/ray/ray_current_cluster, even a dead cluster's, and then refuse num_cpus), and the
cluster it starts listens on 127.0.0.1 only, with token authentication: nobody else on the network
can reach it, and nobody on the machine without the token can join it.
"""

from __future__ import annotations

import logging
import os
import re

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
    if address:
        ray.init(address=address, **common)
    else:
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1, **common)
    return True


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
