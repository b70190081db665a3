"""Where and with what a job was submitted: recorded with it, so a result can be traced to its code."""

from __future__ import annotations

import functools
import platform
import subprocess
from pathlib import Path


@functools.lru_cache(maxsize=1)
def _commit() -> str | None:
    """The checkout's commit (with '+dirty' when it has uncommitted changes); None outside a checkout."""
    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5).stdout.strip()
        if not head:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


@functools.lru_cache(maxsize=1)
def provenance() -> dict:
    from service import __version__

    return {"version": __version__, "commit": _commit(), "host": platform.node(),
            "python": platform.python_version(), "platform": platform.platform()}
