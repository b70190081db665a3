"""What every use case runs against: the settings, the store and the loaded policies."""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Callable, Hashable

from db.store import Store
from service.settings import Settings
from service.usecases.errors import Conflict, InvalidRequest, NotFound, Unavailable, translate
from service.usecases.gate import PLANNING_SHARE, ComputeGate


class PolicyCache:
    """Loaded policies by id; "latest" follows the store, so a newer policy is used on the next
    request without a restart."""

    def __init__(self, store: Store):
        self.store = store
        self._lock = threading.Lock()
        self._loaded: dict[int, object] = {}
        self._robots: dict[int, int] = {}  # policy id -> its robot's id

    def get(self, ref: int | str | None = "latest", *, robot_id: int | None = None, robot_name: str | None = None):
        """The policy with id `ref`, or the newest valid one for "latest"/None (of the robot `robot_id` when
        given: `robot_name` names it in the messages). A policy id of another robot than `robot_id` is a
        Conflict: its controls are another machine's."""
        from workers.policy import load_policy

        if ref in (None, "latest"):
            pid = (self.store.policies.latest_id() if robot_id is None else
                   self.store.policies.latest_id(robot_id=robot_id))
            if pid is None:
                other = robot_name not in (None, "paper")  # the paper's: the message as before robots
                of, flag = (f" for the robot {robot_name!r}", f" --robot {robot_name}") if other else ("", "")
                raise Unavailable(f"no policy has been trained yet{of}: run `hopper train{flag}` (or POST /jobs/train)"
                                  " first")
        else:
            try:
                pid = int(ref)
            except (TypeError, ValueError):
                raise InvalidRequest(f"a policy is named by its id or 'latest', got {ref!r}") from None
            if pid < 1:
                raise InvalidRequest(f"a policy id is a whole number >= 1, got {ref!r}")
        with self._lock:
            if pid not in self._loaded:
                rec = self.store.policies.get(pid, with_checkpoint=False)
                if rec is None:
                    raise NotFound(f"no policy with id {pid}")
                try:
                    self._loaded = {pid: load_policy(self.store, pid)}  # keep one: policies are small, ids few
                except Exception as exc:
                    raise (translate(exc) or exc) from None
                self._robots[pid] = rec.robot_id
            policy, owner = self._loaded[pid], self._robots[pid]
        if robot_id is not None:
            self.check_robot(pid, owner, robot_id, robot_name)
        return policy

    def check_robot(self, policy_id: int, owner: int, robot_id: int, robot_name: str | None = None) -> None:
        """Conflict when the policy (of the robot `owner`) is asked for on another robot: its controls are another
        machine's."""
        if owner == robot_id:
            return
        names = {r.id: r.name for r in self.store.robots.list()}
        theirs, ours = names.get(owner, owner), robot_name or names.get(robot_id, robot_id)
        raise Conflict(f"policy {policy_id} belongs to the robot {theirs!r}, not {ours!r}: name a policy of {ours!r} "
                       f"(GET /policies?robot={ours}) or the policy's own robot ({theirs!r})")

    def robot_id(self, policy_id: int) -> int:
        """The robot a loaded policy belongs to."""
        with self._lock:
            return self._robots[policy_id]


class Drawn:
    """Figures and animations already drawn, by what they show: the rows they are drawn from never
    change, so each is drawn once. Bounded in bytes, not entries (an animation weighs as much as many
    figures; a count would let a few large ones hold any amount of memory, or many small ids evict all):
    the least recently used go first beyond `max_bytes`, and one larger than it is drawn, never kept."""

    def __init__(self, max_bytes: int = 64 * 2**20):
        self.max_bytes = max_bytes
        self.held = 0  # bytes held
        self._lock = threading.Lock()
        self._items: OrderedDict[Hashable, bytes] = OrderedDict()

    def get(self, key: Hashable, draw: Callable[[], bytes]) -> bytes:
        with self._lock:
            if key in self._items:
                self._items.move_to_end(key)
                return self._items[key]
        data = draw()  # outside the lock: two first requests may both draw; both get the same bytes
        if len(data) > self.max_bytes:
            return data
        with self._lock:
            if key not in self._items:
                self._items[key] = data
                self.held += len(data)
            while self.held > self.max_bytes:
                _, dropped = self._items.popitem(last=False)
                self.held -= len(dropped)
        return data


@dataclass
class Context:
    settings: Settings
    store: Store
    policies: PolicyCache = field(init=False)
    gate: ComputeGate = field(init=False)  # the computing slots (HOPPER_PLAN_CONCURRENCY), for every caller
    drawn: Drawn = field(init=False)
    exports: threading.BoundedSemaphore = field(init=False)
    revision: str | None = None  # the schema's revision when the context was opened

    def __post_init__(self) -> None:
        self.policies = PolicyCache(self.store)
        self.drawn = Drawn(self.settings.figure_cache_bytes)
        self.exports = threading.BoundedSemaphore(self.settings.max_exports)
        self.gate = ComputeGate(self.settings.plan_concurrency)

    def plan_deadline(self, time_budget_ms: float | None, received_at: float | None = None) -> float:
        """When planning must stop (time.perf_counter()): PLANNING_SHARE of the time budget
        (HOPPER_PLAN_TIME_BUDGET_MS when none is asked for) after the request arrived (now when it is
        not known); the rest is kept for logging and answering."""
        budget_ms = time_budget_ms or self.settings.plan_time_budget_ms
        return (received_at or time.perf_counter()) + PLANNING_SHARE * budget_ms / 1000.0

    def close(self) -> None:
        self.store.close()


def open_context(settings: Settings, *, migrate: bool | None = None) -> Context:
    """A context on settings.database_url. The embedded SQLite default is migrated here, on
    first use (migrate=None); a server must be at the head revision (`hopper db upgrade`), or
    this raises Unavailable saying so. migrate=True migrates any database (the API's start-up)."""
    try:
        store = Store(settings.database_url, retry_seconds=settings.db_retry_seconds)
        if migrate is None:
            migrate = store.dialect == "sqlite"
        revision = store.migrate() if migrate else store.require_migrated()
    except Exception as exc:
        raise (translate(exc) or exc) from None
    return Context(settings, store, revision=revision)
