"""The job runners that are up for this store: who `hopper optimise` hands its job to."""

from __future__ import annotations

from db.repositories import RunnerRecord
from service.usecases.context import Context

#: A runner beats every poll (HOPPER_JOB_POLL_SECONDS, 1 s by default); one silent this long is taken to be
#: gone (killed without removing its row, or stuck), and a job is not handed to it.
RUNNER_ALIVE_SECONDS = 10.0


def live_runner(ctx: Context) -> RunnerRecord | None:
    """The runner that beat last, if one beat in the last RUNNER_ALIVE_SECONDS; else None."""
    alive = ctx.store.runners.alive(within=RUNNER_ALIVE_SECONDS)
    return alive[0] if alive else None
