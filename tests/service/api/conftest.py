import threading
import time
from contextlib import contextmanager

import pytest
from fastapi.testclient import TestClient

from service.api.app import create_app
from service.settings import Settings
from tests.helpers import store_paper_table
from workers.train import TrainConfig, train_policy

#: quick to fit, and good enough to plan the paper's scenarios
PLAN_CONFIG = TrainConfig(epochs=400, lbfgs_iterations=300, ensemble=1, validation_points=((3.5, 1.3),))


@contextmanager
def clients_on(db_url, tmp_path, **defaults):
    """make(address=None, base_url=None, **settings) -> a started TestClient of an app on db_url (from `address`,
    a (host, port) pair, when given; to the server at base_url, when given); every client made is stopped when the
    block ends."""
    clients = []

    def make(address=None, base_url=None, **settings):
        s = Settings(**{"database_url": db_url, "checkpoint_dir": str(tmp_path / "ck"), "run_jobs": False,
                        **defaults, **settings})
        c = TestClient(create_app(s), **({"client": address} if address else {}),
                       **({"base_url": base_url} if base_url else {}))
        c.__enter__()
        clients.append(c)
        return c

    try:
        yield make
    finally:
        for c in clients:
            c.__exit__(None, None, None)


@pytest.fixture
def make_client(db_url, tmp_path):
    # (the plan rate limit has tests of its own: here it would only count the tests' own plans)
    with clients_on(db_url, tmp_path, plan_rate_limit=None) as make:
        yield make


@pytest.fixture
def client(make_client):
    return make_client()


@pytest.fixture
def trained(client, tmp_path):
    """A store with the paper's table and one policy trained on it."""
    store = client.app.state.context.store
    store_paper_table(store)
    return train_policy(store, config=PLAN_CONFIG, checkpoint_dir=tmp_path / "ck")


@contextmanager
def serving(settings: Settings, app=None, **options):
    """The app (or create_app(settings)) under uvicorn on a free loopback port (real sockets, real
    concurrency); yields its base URL. A test that passes its app can watch its state (its slots).
    options: uvicorn's own (e.g. `hopper serve`'s proxy options)."""
    import uvicorn

    from tests.pgcluster import free_port

    port = free_port()
    srv = uvicorn.Server(uvicorn.Config(app or create_app(settings), host="127.0.0.1", port=port,
                                        log_level="warning", **options))
    thread = threading.Thread(target=srv.run, daemon=True)
    thread.start()
    deadline = time.time() + 60
    while not srv.started and thread.is_alive() and time.time() < deadline:
        time.sleep(0.05)
    assert srv.started, "the API did not start"
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        srv.should_exit = True
        thread.join(timeout=30)
