"""What can go wrong in a use case, by kind, so that each front door answers the same way:
the CLI with one line and an exit status, the REST API with a status code and {"detail": ...}."""

from __future__ import annotations


class UseCaseError(Exception):
    """A request that cannot be served; the message is one line that says why and what to do (any
    client may see it); `detail`, the operator's (the CLI prints it, the API only logs it)."""
    http_status, exit_code = 500, 1

    def __init__(self, message: str = "", detail: str = ""):
        super().__init__(message)
        self.detail = detail


class InvalidRequest(UseCaseError):
    """Bad input: nothing was created or started."""
    http_status, exit_code = 422, 2


class NotFound(UseCaseError):
    """The request names something that does not exist (an id)."""
    http_status, exit_code = 404, 2


class Conflict(UseCaseError):
    """The request does not fit the current state (deleting a running job, ...)."""
    http_status, exit_code = 409, 1


class Unavailable(UseCaseError):
    """A precondition the user cannot fix in the request: no policy yet, the database down."""
    http_status, exit_code = 503, 1


class Abandoned(UseCaseError):
    """The client went away before its answer: the work it asked for was stopped (nothing is stored of a
    benchmark or an execution; a plan is logged as far as it got). 499 is nginx's "client closed request":
    no one reads it."""
    http_status, exit_code = 499, 1


class WorkFailed(UseCaseError):
    """The work started and failed (a job failed, no limit cycle exists); details are stored."""
    http_status, exit_code = 500, 1


def translate(exc: BaseException) -> UseCaseError | None:
    """The use-case error for an exception from the layers below, or None for a bug."""
    from db.errors import Conflict as StoreConflict
    from db.errors import InvalidDatabaseURL, StoreError
    from workers.policy import CheckpointError

    if isinstance(exc, UseCaseError):
        return exc
    if isinstance(exc, InvalidDatabaseURL):
        return InvalidRequest(str(exc))
    if isinstance(exc, StoreConflict):  # a name taken, a robot in use: the request contradicts what is stored
        return Conflict(str(exc))
    if isinstance(exc, (StoreError, CheckpointError)):  # the database down or busy, a refused checkpoint
        return Unavailable(str(exc), getattr(exc, "detail", ""))
    return None
