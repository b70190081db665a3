"""Rate limits in the store: the requests of each computing kind an anonymous client on another
machine may send, and the wrong tokens any address may try (auth throttling)."""

from __future__ import annotations

import math
from typing import Annotated

import anyio
from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials

from service.api.access import WRITE_ROUTE, WriteAccess, _bearer, authenticated, is_this_machine


class PlanRateLimit:
    """At most HOPPER_PLAN_RATE_LIMIT requests of each computing kind (a bucket: plans, /control,
    figures, executions, exports, /stats, logins) per client address without the token; beyond it 429
    with Retry-After. The counts are kept in the store (db/repositories/rate_counts.py: a sliding window
    over fixed windows, one atomic increment a request), so every worker process of `hopper serve
    --workers N` counts against the same limit (counted per process, 2 workers let 6 plans through a
    3-per-minute limit). A request with the token is not counted, nor one from this machine (loopback, or
    one of the machine's own addresses: a researcher's script against their own `hopper serve`); what is limited is an anonymous client on
    another machine (HOPPER_ALLOW_ANONYMOUS=true, or reads open on a served address). Failed token
    checks (a bearer header or a login that does not match) are counted apart, from every address:
    HOPPER_FAILED_AUTH_LIMIT."""

    def __init__(self, rate: str | None, failed_auth: str | None = None):
        from limits import parse

        self.rate = parse(rate) if rate else None
        self.failed_auth = parse(failed_auth) if failed_auth else None

    @staticmethod
    async def _count(request: Request, rate, bucket: str, client: str, *, only_look: bool = False):
        """The store's verdict on one more request (counted unless only_look), from a worker thread: the
        event loop never waits for the database."""
        counts = request.app.state.context.store.rate_counts
        call = counts.peek if only_look else counts.hit
        return await anyio.to_thread.run_sync(
            lambda: call(bucket, client, amount=rate.amount, period=rate.get_expiry()))

    @staticmethod
    def _refuse(verdict, detail: str) -> None:
        raise HTTPException(status_code=429, headers={"Retry-After": str(max(1, math.ceil(verdict.retry_after)))},
                            detail=detail)

    async def __call__(self, request: Request, credentials: HTTPAuthorizationCredentials | None,
                       bucket: str = "plan") -> None:
        client = request.client.host if request.client else "unknown"
        if self.rate is None or is_this_machine(request.scope, client) or authenticated(request, credentials):
            return
        verdict = await self._count(request, self.rate, bucket, client)
        if not verdict.allowed and bucket == "login":  # the token is what a log-in sends: no advice to send it
            self._refuse(verdict, f"more than {self.rate} log-in attempts from {client}; retry later "
                                  "(HOPPER_PLAN_RATE_LIMIT: or use the bearer token, which is not limited)")
        if not verdict.allowed:
            self._refuse(verdict, f"more than {self.rate} {bucket} requests from {client} without the token; retry "
                                  "later (HOPPER_PLAN_RATE_LIMIT limits anonymous clients on other machines: send the "
                                  "bearer token, or run the client on the server's machine: loopback, or one of its own addresses)")

    async def token_checked(self, request: Request, matched: bool) -> None:
        """A token was checked: a wrong one is counted, and once an address sent HOPPER_FAILED_AUTH_LIMIT
        of them every check from it is 429 until the window moves on, the right token's too (else a
        guesser would tell the right one by its answer, and guess on at full speed)."""
        if self.failed_auth is None:
            return
        client = request.client.host if request.client else "unknown"
        verdict = await self._count(request, self.failed_auth, "failed-auth", client, only_look=True)
        if not verdict.allowed:
            self._refuse(verdict, f"more than {self.failed_auth} wrong tokens from {client}; retry later")
        if not matched:
            await self._count(request, self.failed_auth, "failed-auth", client)


def rate_limited(bucket: str):
    """The dependency that counts a request in `bucket` (see PlanRateLimit)."""
    async def limit(request: Request,
                    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)] = None) -> None:
        await request.app.state.plan_rate_limit(request, credentials, bucket)

    return Depends(limit)


PlanRateLimited = rate_limited("plan")


def computing_write_route(bucket: str) -> dict:
    """WRITE_ROUTE for a route that computes in the request: its requests counted in `bucket` too."""
    return {**WRITE_ROUTE, "dependencies": [WriteAccess, rate_limited(bucket)]}
