"""The runner's tests use the use cases' store, context and policy fixtures (tests/service/usecases/conftest.py)."""

from tests.service.usecases.conftest import ctx, paper_job, settings, trained  # noqa: F401
