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
