"""An export's slot (HOPPER_MAX_EXPORTS) comes back when its reader disconnects mid-stream (issue 28).

Starlette streams a plain iterator through an async generator of its own and never closes the
iterator when the client goes; the slot, released in the iterator's `finally`, then came back only
when the garbage collector found the dropped generators (a reference cycle through the cancelled
stream's traceback). The test turns the collector off, so that only an explicit close can free it."""

from __future__ import annotations

import gc
import socket

import pytest

from service.settings import Settings
from tests.helpers import wait_until
from tests.service.api.conftest import serving
from tests.service.api.test_resources import _stock


@pytest.fixture
def no_gc():
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def _stalled_reader(port: int, path: str) -> socket.socket:
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # takes in almost nothing
    s.connect(("127.0.0.1", port))
    s.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
    return s


@pytest.mark.slow
@pytest.mark.parametrize("path", ["/samples.csv", "/jobs/2/samples.csv"])
def test_a_disconnected_readers_export_slot_comes_back_without_the_garbage_collector(db_url, tmp_path, no_gc, path):
    from service.api.app import create_app

    _stock(db_url, tmp_path, extra_rows=20_000, policy=False)  # job 2: the synthetic rows (a few MB of CSV)
    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False,
                        plan_rate_limit=None, max_exports=2)
    app = create_app(settings)
    with serving(settings, app) as base:
        slots = app.state.context.exports
        port = int(base.rsplit(":", 1)[1])
        for round_ in range(3):  # a slot that leaked once would be gone for the next rounds
            readers = [_stalled_reader(port, path) for _ in range(2)]
            wait_until(lambda: slots._value == 0, f"both slots held by stalled readers (round {round_})")
            for s in readers:
                s.close()
            # (a deadline against a leak, not a speed: under a load of 20-30 on 2 cores the stream's thread
            # took over 60 s to see its reader gone)
            wait_until(lambda: slots._value == 2, f"both slots back once the readers went (round {round_})",
                       timeout=240)
