"""The compute gate: one count of slots for the API's event loop and for threads, a thread that holds a turn
takes none again, and a wait that runs out leaves no slot taken."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from service.settings import Settings
from service.usecases.context import Context
from service.usecases.errors import Unavailable
from service.usecases.gate import PLANNING_SHARE, ComputeGate, Turn


def run(awaitable):
    """asyncio.run in a thread of its own: in the suite's process another test's event loop may be running in the
    main thread (Playwright's sync API leaves one there), where asyncio.run refuses to start."""
    out = {}

    def target():
        try:
            out["value"] = asyncio.run(awaitable)
        except BaseException as e:  # handed to the test's thread
            out["error"] = e

    t = threading.Thread(target=target)
    t.start()
    t.join(timeout=120)
    assert not t.is_alive(), "the event loop's work did not end within 120 s"
    if "error" in out:
        raise out["error"]
    return out["value"]


def test_a_thread_and_the_event_loop_share_one_count_of_slots():
    gate = ComputeGate(1)
    held, release = threading.Event(), threading.Event()

    def cli_plan():  # a use case called in its own thread (the CLI's way)
        with gate.turn() as got:
            assert got
            held.set()
            release.wait(30)

    t = threading.Thread(target=cli_plan)
    t.start()
    assert held.wait(30)

    async def main():
        # the only slot is the thread's: a turn that may wait 0.2 s is answered late, not run beside it
        late = await gate.run(Turn(lambda: "ran", until=time.perf_counter() + 0.2, when_late=lambda: "late"))
        with pytest.raises(Unavailable):
            await gate.run(Turn(lambda: "ran", until=time.perf_counter() + 0.2))
        release.set()
        return late, await gate.run(Turn(lambda: "ran", until=time.perf_counter() + 30))

    assert run(main()) == ("late", "ran")
    t.join(30)
    assert (gate.slots.held, gate.slots.waiting) == (0, 0)


def test_work_run_in_its_turn_takes_no_second_slot():
    gate = ComputeGate(1)

    def plan():  # make_plan takes its turn itself: inside the API's turn it is the one it holds
        with gate.turn(until=time.perf_counter()) as got:
            return got, gate.slots.held

    assert run(gate.run(Turn(plan))) == (True, 1)
    assert gate.slots.held == 0


def test_a_wait_that_runs_out_leaves_the_queue_and_takes_no_slot():
    gate = ComputeGate(1)
    assert gate.slots.acquire()
    assert gate.slots.acquire(timeout=0.05) is False and gate.slots.waiting == 0

    async def main():
        waiting = asyncio.create_task(gate.run(Turn(lambda: "ran", until=time.perf_counter() + 30)))
        while gate.slots.waiting == 0:
            await asyncio.sleep(0.01)
        gate.slots.release()  # handed to the waiting task, which runs and gives it back
        return await waiting

    assert run(main()) == "ran"
    assert (gate.slots.held, gate.slots.waiting) == (0, 0)


def test_a_stranger_waits_behind_the_anonymous_share_and_a_priority_turn_does_not():
    gate = ComputeGate(2)  # one slot of the two for strangers
    assert gate.share.acquire()
    quick = lambda: "ran"

    async def main():
        with pytest.raises(Unavailable):
            await gate.run(Turn(quick, until=time.perf_counter() + 0.1), stranger=True)
        return (await gate.run(Turn(quick, until=time.perf_counter() + 5, priority=True), stranger=True),
                await gate.run(Turn(quick, until=time.perf_counter() + 5)))

    assert run(main()) == ("ran", "ran")
    assert (gate.slots.held, gate.share.held) == (0, 1)


def test_the_plan_deadline_is_its_share_of_the_budget_after_the_request_came(tmp_path):
    ctx = Context(Settings(database_url="sqlite://", plan_time_budget_ms=2000), store=None)
    assert ctx.plan_deadline(1000, received_at=50.0) == pytest.approx(50.0 + PLANNING_SHARE * 1.0)
    assert ctx.plan_deadline(None, received_at=50.0) == pytest.approx(50.0 + PLANNING_SHARE * 2.0)  # the default
    before = time.perf_counter()
    assert before + PLANNING_SHARE <= ctx.plan_deadline(1000) <= time.perf_counter() + PLANNING_SHARE
