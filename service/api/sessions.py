"""The dashboard's session: the cookie /ui/login trades the token for (a random id signed with its
issue time, revoked at log-out in the store) and the CSRF token its pages send with every write."""

from __future__ import annotations

import hashlib
import hmac
import secrets
import time

import anyio
from fastapi import Request

from service.settings import Settings

#: The dashboard's cookie: a browser cannot add a bearer header to a page it navigates to, so /ui/login
#: trades the token for this cookie (HttpOnly: no script reads it; SameSite=Strict: no other site sends it).
SESSION_COOKIE = "hopper_session"
#: The header a page's script sends with every change of state it makes with the cookie (CSRF defence:
#: another site's page can neither read the value from the page nor set this header without CORS).
CSRF_HEADER = "x-csrf-token"


def _derived(settings: Settings, purpose: bytes) -> str | None:
    """A value derived from the token (HMAC-SHA256): the same in every worker process, worthless without
    the token, and not the token itself (the cookie and the page never hold it)."""
    if settings.api_token is None:
        return None
    return hmac.new(settings.api_token.get_secret_value().encode(), purpose, hashlib.sha256).hexdigest()


def _session_mac(settings: Settings, issued: int, sid: str) -> str:
    key = _derived(settings, b"hopper-ui-session").encode()
    return hmac.new(key, f"{issued}.{sid}".encode(), hashlib.sha256).hexdigest()


def session_value(settings: Settings, issued: float | None = None) -> str | None:
    """A new session's cookie: `issued.id.mac`, a random id signed with its issue time (HMAC with a key
    derived from the token), so that it is worthless after HOPPER_SESSION_MAX_AGE_SECONDS whatever the
    browser keeps, and no two log-ins share a value. None when no token is set."""
    if settings.api_token is None:
        return None
    issued = int(time.time() if issued is None else issued)
    sid = secrets.token_urlsafe(16)
    return f"{issued}.{sid}.{_session_mac(settings, issued, sid)}"


#: Clock skew between worker processes (or machines) a session's issue time may show.
SESSION_SKEW_SECONDS = 60


def signed_session(settings: Settings, value: str | None, now: float | None = None) -> tuple[str, int] | None:
    """(id, expiry in Unix seconds) of `value` when it is a session cookie this server signed, issued at
    most HOPPER_SESSION_MAX_AGE_SECONDS ago (and not in the future, beyond the skew allowed); else None.
    Whether it was logged out is the store's to say (session_revoked)."""
    if settings.api_token is None or not value:
        return None
    issued, _, rest = value.partition(".")
    sid, _, mac = rest.partition(".")
    if not issued.isdigit() or len(issued) > 12 or not sid or not mac:
        return None
    if not secrets.compare_digest(mac.encode(), _session_mac(settings, int(issued), sid).encode()):
        return None
    age = (time.time() if now is None else now) - int(issued)
    if not -SESSION_SKEW_SECONDS <= age <= settings.session_max_age_seconds:
        return None
    return sid, int(issued) + settings.session_max_age_seconds


def session_valid(settings: Settings, value: str, now: float | None = None) -> bool:
    """`value` is a session cookie this server signed, within its maximum age (revocation aside)."""
    return signed_session(settings, value, now) is not None


def _session_live(request: Request) -> bool:
    """The request's cookie is a signed session within its age that was not logged out (reads the store)."""
    signed = signed_session(request.app.state.settings, request.cookies.get(SESSION_COOKIE))
    return signed is not None and not request.app.state.context.store.revoked_sessions.is_revoked(signed[0])


async def load_session(request: Request) -> None:
    """Every route's first dependency: whether the request's session is live, decided once per request
    and kept in request.state for has_session; the store is read in a worker thread (the event loop never
    waits for it), and only for a cookie whose signature holds."""
    settings = request.app.state.settings
    if signed_session(settings, request.cookies.get(SESSION_COOKIE)) is None:
        request.state.session = False
    else:
        request.state.session = await anyio.to_thread.run_sync(lambda: _session_live(request))


async def revoke_session(request: Request) -> None:
    """Log-out: the request's session id is refused by every worker process until it would have expired."""
    signed = signed_session(request.app.state.settings, request.cookies.get(SESSION_COOKIE))
    if signed is not None:
        sid, expires_at = signed
        store = request.app.state.context.store
        await anyio.to_thread.run_sync(lambda: store.revoked_sessions.revoke(sid, expires_at=expires_at))
    request.state.session = False


def csrf_token(settings: Settings) -> str | None:
    return _derived(settings, b"hopper-ui-csrf")


def has_session(request: Request) -> bool:
    """The request carries a live dashboard session cookie (False when no token is set): as load_session
    found it, or (outside a route) read now."""
    known = getattr(request.state, "session", None)
    return known if known is not None else _session_live(request)
