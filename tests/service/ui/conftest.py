"""The dashboard in a real browser: Playwright (pytest-playwright) driving Debian's Chromium against
the app under uvicorn on a real socket, over a store holding the paper's table and a policy.

Playwright's own browser download cannot be reached from these machines: the browser is
/usr/bin/chromium (package chromium; .ci/run installs it), or HOPPER_TEST_CHROMIUM."""

from __future__ import annotations

import os
import shutil
from urllib.parse import urlsplit

import pytest

from service.settings import Settings
from tests.helpers import store_paper_table
from tests.service.api.conftest import PLAN_CONFIG, serving

CHROMIUM = os.environ.get("HOPPER_TEST_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"


@pytest.fixture(scope="session")
def browser_type_launch_args():
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"no Chromium at {CHROMIUM}: apt-get install chromium (.ci/run does)", pytrace=False)
    # --no-sandbox: CI runs as root, where Chromium's sandbox refuses to start
    return {"executable_path": CHROMIUM, "args": ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"]}


@pytest.fixture(scope="session")
def browser_context_args(ui):
    return {"viewport": {"width": 1280, "height": 800}, "base_url": ui[0]}


@pytest.fixture(scope="session")
def stocked(tmp_path_factory):
    """A SQLite store with the paper's 735 rows (job 1) and one policy trained on them."""
    from db.store import Store
    from workers.train import train_policy

    folder = tmp_path_factory.mktemp("ui")
    url = f"sqlite:///{folder / 'hopper.db'}"
    store = Store(url)
    store.migrate()
    store_paper_table(store)
    train_policy(store, config=PLAN_CONFIG, checkpoint_dir=folder / "ck")
    yield url, folder, store
    store.close()


@pytest.fixture(scope="session")
def ui(stocked, ray_cluster):
    """The dashboard's server (its job runner on the session's Ray cluster): (base URL, store)."""
    url, folder, store = stocked
    settings = Settings(database_url=url, checkpoint_dir=str(folder / "ck"), run_jobs=True, ray_address=ray_cluster,
                        plan_rate_limit=None, job_poll_seconds=0.2)
    with serving(settings) as base:
        yield base, store


class Watch:
    """What a page did wrong: console errors and warnings, uncaught exceptions, failed requests,
    responses >= 400 (except those `allow`ed), and any request to another origin."""

    def __init__(self, page, base: str):
        self.base, self.problems, self.requests, self.allow = urlsplit(base).netloc, [], [], set()
        page.on("console", lambda m: m.type in ("error", "warning") and self.problems.append(f"console {m.type}: {m.text}"))
        page.on("pageerror", lambda e: self.problems.append(f"uncaught: {e}"))
        page.on("requestfailed", lambda r: self.problems.append(f"failed: {r.url} {r.failure}"))
        page.on("request", self._request)
        page.on("response", lambda r: r.status >= 400 and self.problems.append(f"{r.status}: {r.url}"))

    def _request(self, r) -> None:
        self.requests.append(r.url)
        parts = urlsplit(r.url)
        if parts.scheme not in ("data", "blob") and parts.netloc != self.base:
            self.problems.append(f"cross-origin: {r.url}")

    def expected(self, problem: str) -> bool:
        """An error status the test asked for (and Chromium's console line about it), or a favicon's load the
        browser cancelled as the test navigated on (net::ERR_ABORTED: no failure of the page; seen once in CI)."""
        if problem.startswith("failed: ") and "favicon" in problem and problem.endswith("net::ERR_ABORTED"):
            return True
        return any(problem.startswith(f"{code}: ") or f"status of {code} " in problem for code in self.allow)

    def check(self) -> None:
        problems, self.problems = [p for p in self.problems if not self.expected(p)], []
        assert problems == []


@pytest.fixture
def watch(page, ui):
    w = Watch(page, ui[0])
    yield w
    w.check()
