"""Why the store cannot serve a request. Every message is one line that says what to do."""

from __future__ import annotations


class StoreError(RuntimeError):
    """The store cannot serve the request."""


class InvalidDatabaseURL(StoreError):
    """The URL is malformed or names a database this project does not support (bad input)."""


class DatabaseUnavailable(StoreError):
    """The server cannot be reached, or the database is not migrated (a failure, not bad input)."""


class NotMigrated(DatabaseUnavailable):
    """The schema is not at the head revision: `hopper db upgrade` first."""
