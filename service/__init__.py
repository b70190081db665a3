"""The service: planning, use cases, and their front doors (REST API, CLI)."""

from importlib.metadata import PackageNotFoundError, version

try:
    #: The one version string: pyproject.toml's, as installed (the API's OpenAPI document and `hopper --version`).
    __version__ = version("hopper-rrt")
except PackageNotFoundError:  # run from a checkout that was never installed
    __version__ = "0+unknown"
