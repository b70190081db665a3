"""Where the Ray tasks run: a cluster joined by address, or a private local one started here.

Without an address this never joins whatever runs on the machine (`ray.init()` alone would
follow /tmp/ray/ray_current_cluster, even a dead cluster's, and then refuse num_cpus).
"""

from __future__ import annotations

import logging
import os
import re

_ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def ensure_ray(address: str | None = None, num_cpus: int | None = None) -> bool:
    """Join the cluster at `address`, or start a private local one with num_cpus CPUs (default:
    all). Returns True when this call started or joined Ray (the caller shuts it down after)."""
    import ray

    if ray.is_initialized():
        return False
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
