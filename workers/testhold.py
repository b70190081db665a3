"""A hook for tests only: while the file HOPPER_TEST_HOLD_CHUNKS names exists and holds a key, the Ray
tasks answering to that key wait (at most HOLD_LIMIT_S) before they work, so a test that interrupts a
job (a kill, a Ctrl-C, a cancel, a node lost) always lands mid-job, and a test that watches a job's
progress always sees it between the first and the last result. Unset in every real deployment.

The keys: a fixed point (fixed_point_key): an optimisation job's chunks of that point, and a funnels
job's task of it; a trial index (trial_key): the chunk of an execution's trials that holds it.
"""

from __future__ import annotations

import os
import time

TEST_HOLD_ENV = "HOPPER_TEST_HOLD_CHUNKS"
HOLD_LIMIT_S = 600.0


def fixed_point_key(fixed_point) -> str:
    return f"{float(fixed_point[0])!r},{float(fixed_point[1])!r}"


def trial_key(index: int) -> str:
    return f"trial:{int(index)}"


def entered_path(path: str) -> str:
    """The file a held task creates as it starts waiting: the test knows the job got that far."""
    return f"{path}.entered"


def held_for_tests(*keys: str) -> None:
    """Wait while the hold file names one of `keys` (returns at once where the variable is unset)."""
    path = os.environ.get(TEST_HOLD_ENV)
    deadline = time.monotonic() + HOLD_LIMIT_S
    entered = False
    while path and time.monotonic() < deadline:
        try:
            with open(path) as f:
                held = f.read().strip()
        except OSError:
            return  # released (the file is gone)
        if held not in keys:
            return
        if not entered:
            open(entered_path(path), "a").close()
            entered = True
        time.sleep(0.05)
