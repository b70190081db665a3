"""The API against a real Postgres outage (a throwaway cluster stopped and started again, so the shared
server is not touched): 503 with Retry-After while the server is down, a write refused loses and
half-writes nothing, and the same app answers again once the server is back, without a restart."""

from __future__ import annotations

import threading

import pytest
from fastapi.testclient import TestClient

from service.api.app import create_app
from service.settings import Settings
from tests.pgcluster import ThrowawayPostgres, wait_until_ready


class StoppablePostgres(ThrowawayPostgres):
    """A throwaway cluster that can go down and come back with its data (restart() is both at once)."""

    def down(self) -> None:
        self._ctl("stop", "-m", "fast")  # every connection is cut

    def up(self) -> None:
        self._ctl("start")
        assert wait_until_ready(self.admin_url)


@pytest.fixture
def pg(tmp_path):
    with StoppablePostgres() as server:
        yield server


def _client(pg, tmp_path, **settings) -> TestClient:
    s = Settings(database_url=pg.url(), checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, plan_rate_limit=None,
                 **settings)
    return TestClient(create_app(s))


def _job_rows(pg) -> int:
    """Jobs in the store, counted by the server itself (not through the app)."""
    import psycopg

    with psycopg.connect(pg.admin_url) as conn:
        return conn.execute("SELECT count(*) FROM jobs").fetchone()[0]


def test_a_real_outage_answers_503_loses_nothing_and_the_app_recovers(pg, tmp_path):
    with _client(pg, tmp_path, db_retry_seconds=0) as c:
        assert c.get("/jobs").json()["total"] == 0
        job = {"fixed_points": [[2.0, 1.3]], "grid": [2, 4]}
        first = c.post("/jobs/optimise", json=job)
        assert first.status_code == 202, first.text
        pg.down()
        for method, path, body in (("GET", "/jobs", None), ("GET", f"/jobs/{first.json()['job_id']}", None),
                                   ("POST", "/jobs/optimise", job)):
            r = c.request(method, path, json=body)
            assert r.status_code == 503, (path, r.status_code, r.text)
            assert r.headers["retry-after"] == "1"
            detail = r.json()["detail"]
            # where it could not reach, not who asked or the driver's words (no user, no database name)
            assert detail.startswith("cannot reach postgresql at 127.0.0.1:"), detail
            assert "postgres@" not in detail and "/test" not in detail and "refused" not in detail
        pg.up()
        assert _job_rows(pg) == 1  # the refused submission left no row
        listing = c.get("/jobs")  # the same app, its pool's dead connections replaced
        assert listing.status_code == 200 and [j["id"] for j in listing.json()["items"]] == [first.json()["job_id"]]
        again = c.post("/jobs/optimise", json=job)
        assert again.status_code == 202 and _job_rows(pg) == 2


def test_a_request_made_during_an_outage_is_answered_when_the_server_comes_back(pg, tmp_path):
    """With HOPPER_DB_RETRY_SECONDS the read retries its lost connection instead of answering 503."""
    with _client(pg, tmp_path, db_retry_seconds=120) as c:
        assert c.get("/jobs").status_code == 200
        pg.down()
        answer: dict = {}
        reader = threading.Thread(target=lambda: answer.setdefault("r", c.get("/jobs")))
        reader.start()
        reader.join(timeout=2)
        assert reader.is_alive() and not answer, "the read did not wait for the server"
        pg.up()
        reader.join(timeout=120)
        assert not reader.is_alive() and answer["r"].status_code == 200, answer
