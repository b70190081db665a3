"""The dashboard's defences in a real browser: what came from a user or a job is shown, never run; with
HOPPER_API_TOKEN the pages ask for it, keep only an HttpOnly cookie derived from it, and send a CSRF
header with every change of state; the token never appears in a URL."""

from __future__ import annotations

import httpx
import pytest

from db.records import JobKind, JobStatus
from service.settings import Settings
from tests.service.api.conftest import serving
from tests.service.ui.conftest import Watch
from tests.service.ui.test_pages import PAGES

SCRIPT = "<script>window.__pwned = 1</script>"
IMG = '<img src="/pwned.png" onerror="window.__pwned = 2">'
TOKEN = "correct horse battery staple"


def test_script_in_a_jobs_fields_is_shown_as_text_on_every_page(page, watch, ui):
    _base, store = ui
    job = store.jobs.create(kind=JobKind.OPTIMISE, status=JobStatus.RUNNING, n_total=3,
                            parameters={"fixed_points": [[3.5, 1.3]], "note": SCRIPT + IMG},
                            provenance={"version": SCRIPT, "host": IMG, "python": "3", "platform": SCRIPT})
    store.jobs.finish(job.id, JobStatus.FAILED, error=f"worker said {SCRIPT}{IMG}")
    shows = ("/ui/jobs", f"/ui/jobs/{job.id}", "/ui/jobs?status=failed")
    for path in shows + tuple(p for p, _ in PAGES if p.startswith("/ui")):
        page.goto(path)
        page.wait_for_load_state("networkidle")
        assert page.evaluate("() => window.__pwned") is None, path
        if path in shows:
            assert SCRIPT in page.inner_text("main"), path  # shown, as text
        assert page.locator("main script:not([type='application/json'])").count() == 0
    # what a user types comes back in the server's 422 and is shown as text too
    page.goto("/ui/jobs")
    watch.allow.add(422)
    page.fill("#optimise-form [name=fixed_points]", SCRIPT)
    page.click("#optimise-form button[type=submit]")
    page.wait_for_function("() => document.querySelector('#optimise-form [data-error]').textContent.length > 0")
    assert page.evaluate("() => window.__pwned") is None


@pytest.fixture(scope="module")
def guarded(stocked):
    """A second server on the same store, with a token; reads stay open."""
    url, folder, _store = stocked
    with serving(Settings(database_url=url, checkpoint_dir=str(folder / "ck"), run_jobs=False,
                          api_token=TOKEN, plan_rate_limit=None)) as base:
        yield base


@pytest.fixture
def guarded_page(browser, guarded):
    context = browser.new_context(base_url=guarded, viewport={"width": 1280, "height": 800})
    page = context.new_page()
    w = Watch(page, guarded)
    yield page, w, context
    context.close()
    assert not any(TOKEN in u or "correct" in u for u in w.requests)  # never in a URL


def test_with_a_token_the_pages_ask_for_it_and_then_change_state_through_a_session(guarded_page, guarded):
    page, w, context = guarded_page
    page.goto("/ui/jobs")
    assert page.is_visible("#login-form")
    # without the token a change of state is refused, and the page says so
    page.fill("#optimise-form [name=fixed_points]", "3.5, 1.3")
    w.allow.add(401)
    page.click("#optimise-form button[type=submit]")
    page.wait_for_function("() => document.querySelector('#optimise-form [data-error]').textContent.includes('401')")
    # a wrong token is refused; the right one gives an HttpOnly, SameSite=Strict cookie that is not the token
    page.fill("#login-token", "wrong")
    page.press("#login-token", "Enter")
    page.wait_for_function("() => document.querySelector('#session-error').textContent.includes('wrong token')")
    page.fill("#login-token", TOKEN)
    page.press("#login-token", "Enter")
    page.wait_for_selector("#logout")
    (cookie,) = [c for c in context.cookies() if c["name"] == "hopper_session"]
    assert cookie["httpOnly"] and cookie["sameSite"] == "Strict" and TOKEN not in cookie["value"]
    assert page.evaluate("() => document.cookie") == ""  # no script can read it
    csrf = page.get_attribute("meta[name=csrf-token]", "content")
    assert len(csrf) == 64 and csrf != cookie["value"]
    page.fill("#optimise-form [name=fixed_points]", "3.5, 1.3")
    page.click("#optimise-form button[type=submit]")
    page.wait_for_function("() => /job \\d+ queued/.test(document.querySelector('#optimise-form [data-error]').textContent)")
    job_id = int(page.inner_text("#optimise-form [data-error]").split()[1])
    page.click(f"#jobs-table tr[data-job='{job_id}'] [data-action=cancel]")
    page.wait_for_selector(f"#jobs-table tr[data-job='{job_id}'][data-status=cancelled]")
    w.check()
    # the cookie alone does not change state: the CSRF header must come with it (a page on another site
    # can make the browser send the cookie, but can neither read the token from the page nor set the header)
    jar = {"hopper_session": cookie["value"]}
    r = httpx.post(f"{guarded}/jobs/{job_id}/resume", cookies=jar, timeout=10)
    assert r.status_code == 403 and "CSRF" in r.json()["detail"]
    r = httpx.post(f"{guarded}/jobs/{job_id}/resume", cookies=jar, timeout=10,
                   headers={"x-csrf-token": csrf, "origin": "http://evil.example"})
    assert r.status_code == 403 and "cross-site" in r.json()["detail"]
    r = httpx.post(f"{guarded}/jobs/{job_id}/resume", cookies=jar, headers={"x-csrf-token": csrf}, timeout=10)
    assert r.status_code == 202
    # logging out drops the cookie: the form is refused again
    page.click("#logout")
    page.wait_for_selector("#login-form")
    assert not [c for c in context.cookies() if c["name"] == "hopper_session"]


def test_with_token_reads_the_pages_send_a_visitor_to_log_in_first(browser, stocked):
    url, folder, _store = stocked
    with serving(Settings(database_url=url, checkpoint_dir=str(folder / "ck"), run_jobs=False, api_token=TOKEN,
                          api_token_reads=True, plan_rate_limit=None)) as base:
        context = browser.new_context(base_url=base)
        page = context.new_page()
        w = Watch(page, base)
        page.goto("/ui/table?job_id=1")
        assert "/ui/login?next=" in page.url
        page.fill("#login-token", TOKEN)
        page.press("#login-token", "Enter")
        page.wait_for_selector("#samples-table tr[data-id]")
        assert page.url.endswith("/ui/table?job_id=1")  # where it was going
        w.check()
        assert not any(TOKEN in u for u in w.requests)
        context.close()
