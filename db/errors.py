"""Why the store cannot serve a request. Every message is one line that says what to do."""

from __future__ import annotations


class StoreError(RuntimeError):
    """The store cannot serve the request. The message names the database by its kind and host at
    most (it may be shown to any client); `detail` holds the URL without its password and the
    driver's own line, for the operator (the CLI prints it, the API logs it)."""

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail


class InvalidDatabaseURL(StoreError):
    """The URL is malformed or names a database this project does not support (bad input)."""


class DatabaseUnavailable(StoreError):
    """The server cannot be reached, or the database is not migrated (a failure, not bad input)."""


class DatabaseBusy(DatabaseUnavailable):
    """Every connection of the pool is in use: the request is refused at once (503, retry)."""


class NotMigrated(DatabaseUnavailable):
    """The schema is not at the head revision: `hopper db upgrade` first."""


class Conflict(StoreError):
    """The request contradicts what is stored (a 409, not a failure): the caller changes its request."""


class AlreadyExists(Conflict):
    """A row with this unique name is stored already."""

    def __init__(self, what: str, name: str):
        super().__init__(f"{what} {name!r} exists already: choose another name")
        self.what, self.name = what, name


#: How a usage count reads, per table: (one, many).
_NOUNS = {"jobs": ("job", "jobs"), "fixed_points": ("fixed point", "fixed points"), "policies": ("policy", "policies"),
          "plans": ("plan", "plans"), "executions": ("execution", "executions"),
          "benchmarks": ("benchmark", "benchmarks"), "funnels": ("funnel", "funnels")}


def describe_usage(usage: dict[str, int]) -> str:
    """{"jobs": 3, "policies": 1} as "3 jobs, 1 policy"."""
    return ", ".join(f"{n} {_NOUNS.get(t, (t, t))[n != 1]}" for t, n in usage.items() if n)


class InUse(Conflict):
    """A stored row that other rows use cannot be changed or deleted; `usage` counts them per table."""

    def __init__(self, usage: dict[str, int], name: str):
        super().__init__(f"robot {name!r} is used by {describe_usage(usage)}: add a new robot instead")
        self.usage, self.name = dict(usage), name
