"""A job's progress on the terminal: the job run here (its driver in this process, a progress bar), or handed
to a runner and followed from its row in the store (the same bar); Ctrl-C cancels it either way."""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager

import click

from service.cli.render import console
from service.usecases.errors import Conflict, WorkFailed

#: After Ctrl-C the driver has this long to mark its job cancelled and leave Ray (alone: under a second; at
#: load 13 on 2 cores: 2-4 s); then it exits 130 anyway, printing every thread's stack, so a Ctrl-C always ends it.
INTERRUPT_EXIT_SECONDS = 20.0
#: How often a job handed to a runner is read back from the store (its driver writes its counters every second).
FOLLOW_SECONDS = 0.1
#: The same on Postgres, where each change of the job's row wakes the follower at once (NOTIFY): a read at least
#: this often (a claim's and a driver's silence are told by the clock, not by a change).
LISTENED_FOLLOW_SECONDS = 1.0
#: A handed-over job that no runner has claimed in this long is run here (its runner died after its last beat).
CLAIM_SECONDS = 15.0


def _exit_now(message: str) -> None:
    """Exit 130 at once (no interpreter teardown, which has nothing left to do for the job): stderr says why."""
    try:
        sys.stdout.flush()
        sys.stderr.write(f"\n{message}\n")
        sys.stderr.flush()
    finally:
        os._exit(130)


@contextmanager
def bounded_interrupt(job_id: int, seconds: float = INTERRUPT_EXIT_SECONDS):
    """Ctrl-C raises KeyboardInterrupt as usual (the driver marks the job cancelled, keeps its rows and leaves
    Ray) and starts a clock: a process still there `seconds` later prints every thread's stack and exits 130.
    A second Ctrl-C exits at once. Outside the main thread (no signals there) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def too_long():
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        _exit_now(f"interrupted: job {job_id}'s clean-up took over {seconds:g} s (stacks above); exiting now. "
                  f"If `hopper jobs show {job_id}` still says running, `hopper jobs cancel {job_id}` marks it.")

    timer = threading.Timer(seconds, too_long)
    timer.daemon = True

    def on_sigint(signum, frame):
        if timer.is_alive():
            _exit_now(f"interrupted twice: exiting now; job {job_id} may still say running "
                      f"(`hopper jobs cancel {job_id}` marks it)")
        timer.start()
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
        timer.cancel()  # the work ended of itself (an interrupt it handled): nothing left to bound
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def _bar(job_id: int, infeasible: bool):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("[bold]job {task.fields[job]}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("infeasible {task.fields[failed]}" if infeasible else ""), TimeElapsedColumn(),
                  console=console(stderr=True), transient=False) as bar:
        task = bar.add_task("optimise", total=None, job=job_id, failed=0)
        yield bar, lambda total, done, failed: bar.update(task, total=total, completed=done, failed=failed)


def run_with_progress(ctx, job_id: int, *, resume: str | None = None, infeasible: bool = True):
    """Run the job here with a progress bar on stderr; Ctrl-C cancels it and keeps its rows.
    resume: the command that finishes it (default `hopper optimise --resume`); infeasible: show that count."""
    from service.runner.drivers import run_job

    with _bar(job_id, infeasible) as (bar, show):
        try:
            with bounded_interrupt(job_id):
                return run_job(ctx, job_id, on_progress=lambda p: show(p.n_total, p.n_done, p.n_infeasible))
        except KeyboardInterrupt:
            bar.stop()
            # the job row is marked and Ray left: nothing of the job is left to the interpreter's teardown
            _exit_now(f"interrupted: job {job_id} cancelled; its stored rows are kept. "
                      f"Finish it with: {resume or f'hopper optimise --resume {job_id}'}")
        except Conflict:
            bar.stop()
            raise


def _stalled(ctx, job, handed_at: float) -> str | None:
    """Why the job should be run here after all: not claimed in CLAIM_SECONDS, or its driver silent for
    HOPPER_STALE_JOB_SECONDS (taken over by compare-and-set: of this and another runner, one wins); else None."""
    from db.records import JobStatus

    store, name = ctx.store, f"hopper optimise {os.getpid()}"
    if job.status == JobStatus.QUEUED and time.monotonic() - handed_at > CLAIM_SECONDS:
        if store.jobs.claim(job.id, runner=name):
            return f"no runner took job {job.id} in {CLAIM_SECONDS:g} s"
    elif (job.status == JobStatus.RUNNING and _silent(job, ctx.settings.stale_job_seconds)
          and store.jobs.take_over(job.id, name, silent_for=ctx.settings.stale_job_seconds)):
        return f"job {job.id}'s driver has been silent for {ctx.settings.stale_job_seconds:g} s"
    return None


def _silent(job, seconds: float) -> bool:
    """The row just read says its driver has been silent for `seconds` (take_over's own test, on the same
    clock): only then is the take-over tried, a write that was made on every read of the row before (10 a
    second for the whole job)."""
    from datetime import datetime, timedelta, timezone

    last = job.heartbeat_at or job.updated_at
    return last is None or last < datetime.now(timezone.utc) - timedelta(seconds=seconds)


def follow_runner(ctx, job_id: int) -> bool:
    """Show the progress of a job a runner drives, from its row, to its end. Ctrl-C cancels it (its driver sees
    that in the row and stops; its rows stay). True when it completed there; False when it stalled and was
    claimed for this process instead (the caller runs it here); WorkFailed or Conflict as run_job raises them."""
    from db.notify import CHANGED
    from db.records import JobStatus
    from service.usecases.jobs import cancel_job

    handed_at = time.monotonic()
    # listening before the first read: a change after it is never missed (Postgres; on SQLite its waits are sleeps)
    changes = ctx.store.listen(CHANGED) if ctx.settings.listen_for_jobs else None
    period = LISTENED_FOLLOW_SECONDS if changes is not None and changes.listening else FOLLOW_SECONDS
    with _bar(job_id, True) as (bar, show):
        try:
            while True:
                job = ctx.store.jobs.require(job_id)
                show(job.n_total or None, job.n_done, job.n_infeasible)
                if job.status.finished:
                    break
                why = _stalled(ctx, job, handed_at)
                if why is not None:
                    bar.stop()
                    click.echo(f"{why}: running it here", err=True)
                    return False
                if changes is not None:
                    changes.wait(period, payload=job_id)
                else:
                    time.sleep(FOLLOW_SECONDS)
        except KeyboardInterrupt:
            bar.stop()
            try:
                cancel_job(ctx, job_id)
            except Conflict:  # it finished meanwhile
                pass
            _exit_now(f"interrupted: job {job_id} cancelled; its stored rows are kept. "
                      f"Finish it with: hopper optimise --resume {job_id}")
        finally:
            if changes is not None:
                changes.close()
    if job.status == JobStatus.FAILED:
        raise WorkFailed(f"job {job_id} failed: {job.error}")
    if job.status == JobStatus.CANCELLED:
        raise Conflict(f"job {job_id} was cancelled; its rows are kept (resume it to finish)")
    return True


def run_chained(ctx, job_id: int, what: str, *, here: bool) -> str:
    """A job another one queued (the funnels after a training): handed to a live runner unless `here`, as
    `hopper optimise` does; else claimed for this process (compare-and-set: a runner that polled first keeps
    it, and is followed) and run here. Says which on stderr; returns it ("ran here" or "ran on <runner>")."""
    import socket

    from service.usecases.runners import live_runner

    runner = None if here else live_runner(ctx)
    me = f"{socket.gethostname()}/{os.getpid()}"  # the name its driver here beats with (workers.jobs.driver_name)
    if runner is None and ctx.store.jobs.claim(job_id, runner=me):
        click.echo(f"job {job_id}: {what}, running here", err=True)
        run_with_progress(ctx, job_id, resume=f"hopper jobs resume {job_id}", infeasible=False)
        return "ran here"
    name = runner.name if runner is not None else ctx.store.jobs.require(job_id).runner
    click.echo(f"job {job_id}: {what}, handed to {name}", err=True)
    if follow_runner(ctx, job_id):
        return f"ran on {name}"
    run_with_progress(ctx, job_id, resume=f"hopper jobs resume {job_id}", infeasible=False)
    return "ran here (its runner did not finish it)"
