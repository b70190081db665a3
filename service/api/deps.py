"""Typed dependencies of the routes (as in the FastAPI full-stack template)."""

from __future__ import annotations

import threading
from typing import Annotated

from fastapi import Depends, HTTPException, Request

from db.store import Store
from service.settings import Settings


class NoPolicyError(RuntimeError):
    pass


class PolicyCache:
    """The latest valid policy, reloaded when a newer one appears in the store (no restart needed)."""

    def __init__(self, store: Store):
        self.store = store
        self._lock = threading.Lock()
        self._policy = None

    def latest(self):
        from workers.policy import load_policy

        pid = self.store.latest_policy_id()
        if pid is None:
            raise NoPolicyError("no policy has been trained yet: POST /jobs/train (or run `hopper train`) first")
        with self._lock:
            if self._policy is None or self._policy.policy_id != pid:
                self._policy = load_policy(self.store, pid)
            return self._policy


def get_store(request: Request) -> Store:
    return request.app.state.store


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_policies(request: Request) -> PolicyCache:
    return request.app.state.policies


def latest_policy_or_503(policies: PolicyCache):
    """Called inside the route, after the body was validated: a bad request is a 422 even with no policy."""
    try:
        return policies.latest()
    except NoPolicyError as exc:
        raise HTTPException(status_code=503, detail=str(exc)) from None


StoreDep = Annotated[Store, Depends(get_store)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
PoliciesDep = Annotated[PolicyCache, Depends(get_policies)]
