"""Two worker processes' stores racing for one shared count: the tests of the limits kept in the store."""

from __future__ import annotations

import threading

from db.store import Store


def race_two_engines(db_url: str, call, *, threads: int = 8, calls: int = 3) -> list:
    """Every answer of `call(store, k)` made `calls` times by each of `threads` threads started at once, the
    threads taking turns between two engines on db_url (as two worker processes have)."""
    stores = [Store(db_url, retry_seconds=30) for _ in range(2)]
    for s in stores:
        s.migrate()
    answers, go = [], threading.Barrier(threads)

    def client(k):
        go.wait()
        for _ in range(calls):
            answers.append(call(stores[k % 2], k))

    started = [threading.Thread(target=client, args=(k,)) for k in range(threads)]
    for t in started:
        t.start()
    for t in started:
        t.join(timeout=120)
    try:
        assert not any(t.is_alive() for t in started), "a racing thread did not finish in 120 s"
        return answers
    finally:
        for s in stores:
            s.close()
