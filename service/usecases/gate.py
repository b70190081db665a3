"""The compute gate: HOPPER_PLAN_CONCURRENCY slots that plans, executions, benchmarks, control and figures take
in turn, one gate for the API's event loop and for a use case's thread alike.

Planning holds the GIL: plans computed one or two at a time each run at full speed, where thirty-two at once
would all crawl past their budgets. The API waits for a slot in the event loop, holding no thread (thirty
waiting plans keep no thread from /health); the CLI and a use case called directly wait in their thread. A
thread that already holds a turn (the API took it before handing the work to the thread) takes none again.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Generic, Iterator, TypeVar

import anyio
from anyio.lowlevel import checkpoint_if_cancelled

from service.usecases.errors import Unavailable

T = TypeVar("T")
#: How long a figure or an animation waits for a computing slot before it is answered 503 (retry).
FIGURE_WAIT_SECONDS = 10.0
#: How long a robot's /control waits for a computing slot: its next hop will not wait longer.
CONTROL_WAIT_SECONDS = 5.0
#: The share of a plan's time budget planning may use; the rest is for logging and answering.
PLANNING_SHARE = 0.9


def anonymous_slots(plan_concurrency: int) -> int:
    """The computing slots anonymous requests may hold at once: all but one (at least one), so a token
    holder's request and a robot's /control always find one that anonymous load cannot take."""
    return max(1, plan_concurrency - 1)


class _Waiter:
    """One waiting thread (an Event) or task (a future on its loop); granted under the slots' lock."""

    def __init__(self, loop: asyncio.AbstractEventLoop | None = None):
        self.loop, self.granted = loop, False
        self.event = threading.Event() if loop is None else None
        self.future = loop.create_future() if loop is not None else None

    def grant(self) -> None:
        self.granted = True
        if self.event is not None:
            self.event.set()
        else:
            self.loop.call_soon_threadsafe(lambda: self.future.done() or self.future.set_result(None))


class Slots:
    """A counting semaphore, first come first served, that threads and event-loop tasks wait on alike."""

    def __init__(self, total: int):
        self.total = total
        self.held = 0
        self._lock = threading.Lock()
        self._waiters: deque[_Waiter] = deque()

    @property
    def waiting(self) -> int:
        return len(self._waiters)

    def _take_or_queue(self, loop=None) -> _Waiter | None:
        """Under the lock: a free slot taken (None), or this caller queued behind the ones waiting."""
        if self.held < self.total and not self._waiters:
            self.held += 1
            return None
        waiter = _Waiter(loop)
        self._waiters.append(waiter)
        return waiter

    def _withdraw(self, waiter: _Waiter) -> bool:
        """Under the lock: True when the slot was granted meanwhile (the caller holds it), else it leaves the queue."""
        if not waiter.granted:
            self._waiters.remove(waiter)
        return waiter.granted

    def acquire(self, timeout: float | None = None) -> bool:
        with self._lock:
            waiter = self._take_or_queue()
        if waiter is None or waiter.event.wait(timeout):
            return True
        with self._lock:
            return self._withdraw(waiter)

    async def acquire_async(self) -> None:
        await checkpoint_if_cancelled()  # a wait already over takes no slot
        with self._lock:
            waiter = self._take_or_queue(asyncio.get_running_loop())
        if waiter is None:
            return
        try:
            await waiter.future
        except BaseException:  # cancelled (its wait ran out): a slot granted meanwhile is passed on
            with self._lock:
                if self._withdraw(waiter):
                    self._release()
            raise

    def release(self) -> None:
        with self._lock:
            self._release()

    def _release(self) -> None:
        if self._waiters:
            self._waiters.popleft().grant()  # handed over: as many held as before
        else:
            self.held -= 1


@contextlib.asynccontextmanager
async def _taken(slots: Slots | None):
    """A slot of `slots` held for the block (none asked for when it is None)."""
    if slots is None:
        yield
        return
    await slots.acquire_async()
    try:
        yield
    finally:
        slots.release()


@dataclass(frozen=True)
class Turn(Generic[T]):
    """Work that waits for a computing slot: until `until` (time.perf_counter(); None: as long as it takes),
    then when_late() in its place (a plan answers time_budget_exceeded), or Unavailable (503).
    priority: it skips the anonymous share (a robot's /control)."""

    work: Callable[[], T]
    until: float | None = None
    when_late: Callable[[], T] | None = None
    priority: bool = False

    @classmethod
    def figure(cls, work: Callable[[], T]) -> "Turn[T]":
        return cls(work, until=time.perf_counter() + FIGURE_WAIT_SECONDS)

    @classmethod
    def control(cls, work: Callable[[], T]) -> "Turn[T]":
        return cls(work, until=time.perf_counter() + CONTROL_WAIT_SECONDS, priority=True)


class ComputeGate:
    """The computing slots, and the anonymous share of them (anonymous_slots) a stranger takes first."""

    def __init__(self, slots: int):
        self.slots = Slots(slots)
        self.share = Slots(anonymous_slots(slots))
        self._holding = threading.local()

    @contextlib.contextmanager
    def turn(self, until: float | None = None) -> Iterator[bool]:
        """A slot for this thread (True), or False when none came by `until`; none taken again by a
        thread that holds one."""
        if getattr(self._holding, "turn", False):
            yield True
            return
        got = self.slots.acquire(None if until is None else max(until - time.perf_counter(), 0.0))
        try:
            yield got
        finally:
            if got:
                self.slots.release()

    def _held(self, work: Callable[[], T]) -> T:
        self._holding.turn = True
        try:
            return work()
        finally:
            self._holding.turn = False

    async def run(self, turn: Turn[T], *, stranger: bool = False) -> T:
        """turn.work() in a worker thread once a slot is free, waiting in the event loop (no thread held);
        a stranger's (not a priority turn) first takes a slot of the anonymous share."""
        wait = float("inf") if turn.until is None else turn.until - time.perf_counter()
        share = self.share if stranger and not turn.priority else None
        with anyio.move_on_after(wait):
            async with _taken(share), _taken(self.slots):
                return await anyio.to_thread.run_sync(self._held, turn.work)
        if turn.when_late is not None:
            return await anyio.to_thread.run_sync(turn.when_late)
        raise Unavailable("busy: every computing slot is taken (HOPPER_PLAN_CONCURRENCY); retry")
