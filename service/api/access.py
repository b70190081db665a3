"""Who may do what: the bearer token, the dashboard's session with its CSRF header, cross-site
requests, and who is a stranger (an anonymous client on another machine). Each refusal answers with
the API's one error shape, {"detail": ...}."""

from __future__ import annotations

import functools
import ipaddress
import secrets
import socket
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from service.api.sessions import CSRF_HEADER, csrf_token, has_session
from service.settings import Settings

_bearer = HTTPBearer(auto_error=False, description="HOPPER_API_TOKEN, when the server has one set")


def _has_token(settings: Settings, credentials: HTTPAuthorizationCredentials | None) -> bool:
    """The request carries the server's token (False when none is set)."""
    if credentials is None or credentials.scheme.lower() != "bearer":
        return False
    return token_matches(settings, credentials.credentials)


def token_matches(settings: Settings, token: str) -> bool:
    """`token` is the server's token (False when none is set); compare_digest takes the same time wherever
    the strings differ."""
    return settings.api_token is not None and secrets.compare_digest(token.encode(),
                                                                     settings.api_token.get_secret_value().encode())


def same_site(request: Request) -> bool:
    """Not sent by another site's page: browsers say so in Sec-Fetch-Site, else the Origin names the host.
    A client that is not a browser sends neither (and is not a CSRF vector)."""
    site = request.headers.get("sec-fetch-site")
    if site is not None:
        return site in ("same-origin", "none")
    origin = request.headers.get("origin")
    if origin is None:
        return True
    from urllib.parse import urlsplit

    return urlsplit(origin).netloc == request.headers.get("host")


async def _check(request: Request, credentials: HTTPAuthorizationCredentials | None, *, changes_state: bool) -> None:
    settings: Settings = request.app.state.settings
    if credentials is not None and settings.api_token is not None:  # a guess is counted (HOPPER_FAILED_AUTH_LIMIT)
        await request.app.state.plan_rate_limit.token_checked(request, _has_token(settings, credentials))
    if _has_token(settings, credentials):
        return
    if changes_state and not same_site(request):
        # a state change another site's page made a browser send (a form posted to /jobs/1/cancel, say)
        raise HTTPException(status_code=403, detail="cross-site request refused (CSRF): send it from this "
                                                    "server's pages or with the bearer token")
    if settings.api_token is None:
        return
    if has_session(request):
        want = csrf_token(settings)
        if not changes_state or secrets.compare_digest(request.headers.get(CSRF_HEADER, "").encode(), want.encode()):
            return
        raise HTTPException(status_code=403, detail=f"the page's CSRF token is missing or wrong ({CSRF_HEADER}); "
                                                    "reload the page")
    raise HTTPException(status_code=401, detail="a valid bearer token is required (Authorization: Bearer <token>)",
                        headers={"WWW-Authenticate": 'Bearer realm="hopper-rrt"'})


async def require_same_site(request: Request) -> None:
    """The pages' own session routes (log in, log out): no other site's page may call them."""
    if not same_site(request):
        raise HTTPException(status_code=403, detail="cross-site request refused (CSRF)")


async def require_write(request: Request,
                        credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """Routes that change state (jobs, training, executions) need the token whenever one is set (or the
    dashboard's session cookie with its CSRF header); from another site's page they are refused always."""
    await _check(request, credentials, changes_state=True)


async def require_read(request: Request,
                       credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
    """Reads and plans need it only when HOPPER_API_TOKEN_READS=true. A token sent where none is needed
    is checked all the same: a wrong one is 401 and counted (HOPPER_FAILED_AUTH_LIMIT), not served as an
    anonymous client's request without a word (its plans cut to the stranger's ceiling, its guesses free)."""
    settings: Settings = request.app.state.settings
    if settings.api_token_reads:
        await _check(request, credentials, changes_state=False)
    elif credentials is not None and settings.api_token is not None and not _changes_state(request):
        matched = _has_token(settings, credentials)
        await request.app.state.plan_rate_limit.token_checked(request, matched)
        if not matched:
            raise HTTPException(status_code=401, headers={"WWW-Authenticate": 'Bearer realm="hopper-rrt"'},
                                detail="the bearer token sent is not this server's (HOPPER_API_TOKEN): send the "
                                       "right one, or none to be served as an anonymous client")


def _changes_state(request: Request) -> bool:
    """The route is a write (require_write checks its token, and counts it once)."""
    route = request.scope.get("route")
    return bool((getattr(route, "openapi_extra", None) or {}).get(CHANGES_STATE))


def bearer_of(request: Request) -> HTTPAuthorizationCredentials | None:
    """The request's Authorization header as the bearer scheme reads it (for code outside a dependency)."""
    scheme, _, token = request.headers.get("authorization", "").partition(" ")
    return HTTPAuthorizationCredentials(scheme=scheme, credentials=token.strip()) if token else None


def authenticated(request: Request, credentials: HTTPAuthorizationCredentials | None) -> bool:
    """The request carries the server's token, or the dashboard's session (False when none is set:
    every client is anonymous)."""
    return _has_token(request.app.state.settings, credentials) or has_session(request)


def is_stranger(request: Request) -> bool:
    """An anonymous client on another machine of a server that tells clients apart (it has a token, or
    was told to serve anonymous clients): its plans get the smaller ceiling and the anonymous share
    of the computing slots. A server without either is reached from this machine only."""
    settings: Settings = request.app.state.settings
    if settings.api_token is None and not settings.allow_anonymous:
        return False
    client = request.client.host if request.client else None
    return not is_this_machine(request.scope, client) and not authenticated(request, bearer_of(request))


async def is_anonymous(request: Request,
                       credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> bool:
    return not authenticated(request, credentials)


Anonymous = Annotated[bool, Depends(is_anonymous)]
WriteAccess = Depends(require_write)
ReadAccess = Depends(require_read)

#: What a route that changes state declares: the token check, and a mark in its OpenAPI operation.
CHANGES_STATE = "x-changes-state"
WRITE_ROUTE = {"dependencies": [WriteAccess], "openapi_extra": {CHANGES_STATE: True}}


def _ip(host: str | None):
    """host as an address (an IPv4-mapped IPv6 one as its IPv4 address); None if it is not one."""
    try:
        ip = ipaddress.ip_address((host or "").split("%")[0])
    except ValueError:
        return None
    return ip.ipv4_mapped if ip.version == 6 and ip.ipv4_mapped else ip


@functools.cache
def machine_addresses() -> frozenset:
    """This machine's own (non-loopback) addresses, found once: those its host name resolves to, and the
    ones it sends from towards other networks (a UDP socket's connect() picks the route's source address
    and sends nothing). The host name often resolves to 127.0.1.1 only, hence the second."""
    found = set()
    try:
        found.update(info[4][0] for info in socket.getaddrinfo(socket.gethostname(), None))
    except OSError:
        pass
    for family, somewhere in ((socket.AF_INET, "192.0.2.1"), (socket.AF_INET6, "2001:db8::1")):  # documentation nets
        try:
            with socket.socket(family, socket.SOCK_DGRAM) as s:
                s.connect((somewhere, 9))
                found.add(s.getsockname()[0])
        except OSError:
            pass  # no route of that family
    return frozenset(ip for ip in map(_ip, found) if ip is not None and not ip.is_loopback and not ip.is_unspecified)


def is_this_machine(scope, host: str | None) -> bool:
    """A client on this machine: loopback, one of machine_addresses(), or the very address its connection
    reached (scope["server"]: a client on this machine that dials the LAN address sends from it)."""
    ip = _ip(host)
    if ip is None:
        return False
    server = _ip((scope.get("server") or (None,))[0])
    return ip.is_loopback or ip in machine_addresses() or (server is not None and ip == server)
