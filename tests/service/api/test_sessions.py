"""The dashboard's session cookie is signed with its issue time and expires (issue 28: it was a fixed
function of the token, valid for ever and after log-out)."""

import time

from service.api.sessions import SESSION_COOKIE, session_valid, session_value

TOKEN = "u7Yq3vN1-kR8sW2xZp4LmT6bH9cJdFeG"
WRITE = {"fixed_points": [[3, 1.5]], "grid": [2, 3]}


def _writes(c, cookie: str) -> int:
    from service.api.sessions import csrf_token

    c.cookies.clear()
    c.cookies.set(SESSION_COOKIE, cookie)
    return c.post("/jobs/optimise", json=WRITE, headers={"x-csrf-token": csrf_token(c.app.state.settings)}).status_code


def test_a_session_is_valid_for_its_max_age_only(make_client):
    c = make_client(api_token=TOKEN, session_max_age_seconds=3600)
    settings = c.app.state.settings
    r = c.post("/ui/session", json={"token": TOKEN})
    assert r.status_code == 200 and "Max-Age=3600" in r.headers["set-cookie"]
    fresh = c.cookies[SESSION_COOKIE]
    assert _writes(c, fresh) == 202
    now = time.time()
    old = session_value(settings, issued=now - 3601)
    assert session_valid(settings, old, now=now - 2) and not session_valid(settings, old, now=now)
    assert _writes(c, old) == 401  # signed by this server, but older than HOPPER_SESSION_MAX_AGE_SECONDS
    assert _writes(c, session_value(settings, issued=now + 3600)) == 401  # issued in the future


def test_a_session_cannot_be_made_without_the_token_or_moved_in_time(make_client):
    import hashlib
    import hmac

    c = make_client(api_token=TOKEN)
    settings = c.app.state.settings
    first, second = session_value(settings), session_value(settings)
    assert first != second  # a random id per log-in
    issued, sid, mac = first.split(".")
    assert _writes(c, f"{int(issued) + 60}.{sid}.{mac}") == 401  # the issue time is signed
    # the value of the first pass (an HMAC of the token alone) is no longer a session
    fixed = hmac.new(TOKEN.encode(), b"hopper-ui-session", hashlib.sha256).hexdigest()
    assert _writes(c, fixed) == 401
    other = make_client(api_token="x" * 32).app.state.settings
    assert _writes(c, session_value(other)) == 401
    for junk in ("", "..", "1.a.", "99999999999999999999.a.b", f"{issued}.{sid}"):
        assert not session_valid(settings, junk)


def test_a_cookie_saved_before_log_out_is_refused_after_it_by_every_process(make_client):
    """On 4720097 log-out only asked the browser to drop the cookie: a copy of it (saved, stolen) still
    wrote. Now its id is revoked in the store, so this app and another on the same store (a second
    worker process) refuse it; a new log-in works, and the revocation is dropped once the session
    would have expired anyway."""
    c = make_client(api_token=TOKEN)
    other = make_client(api_token=TOKEN)  # another worker process of the same service: the same store
    assert c.post("/ui/session", json={"token": TOKEN}).status_code == 200
    saved = c.cookies[SESSION_COOKIE]
    assert _writes(c, saved) == 202 and _writes(other, saved) == 202
    c.cookies.set(SESSION_COOKIE, saved)
    out = c.delete("/ui/session")
    assert out.status_code == 200 and out.json() == {"logged_in": False}
    assert _writes(c, saved) == 401 and _writes(other, saved) == 401
    c.cookies.clear()
    assert c.post("/ui/session", json={"token": TOKEN}).status_code == 200
    assert _writes(c, c.cookies[SESSION_COOKIE]) == 202  # a new session is not the revoked one
    revoked = c.app.state.context.store.revoked_sessions
    issued, sid, _mac = saved.split(".")
    assert revoked.is_revoked(sid) and revoked.count() == 1
    expires = int(issued) + c.app.state.settings.session_max_age_seconds
    revoked.revoke("another", expires_at=expires + 3600, now=expires + 1)  # a later log-out prunes it
    assert not revoked.is_revoked(sid) and revoked.count() == 1


def test_a_logged_out_session_sees_the_pages_as_logged_out(make_client):
    c = make_client(api_token=TOKEN, api_token_reads=True)
    c.post("/ui/session", json={"token": TOKEN})
    saved = c.cookies[SESSION_COOKIE]
    assert c.get("/ui/jobs", follow_redirects=False).status_code == 200
    c.delete("/ui/session")
    c.cookies.set(SESSION_COOKIE, saved)
    r = c.get("/ui/jobs", follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"].startswith("/ui/login")
    assert c.get("/stats").status_code == 401
