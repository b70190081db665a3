"""docker-compose.yml is valid against the Compose specification's schema, sets only settings the code
reads, and runs only real commands (the stack itself: tests/test_compose_stack.py as local processes,
`make deploy-test` in Docker)."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml

from tests.conftest import REPO, SHARED_REFERENCE

#: The Compose Specification's schema, vendored (tests/data/README.md); shared/schemas holds the same bytes.
SCHEMA = REPO / "tests" / "data" / "compose-spec.json"
SHARED_SCHEMA = SHARED_REFERENCE.parent / "schemas" / "compose-spec.json"


@pytest.fixture(scope="module")
def compose():
    return yaml.safe_load((REPO / "docker-compose.yml").read_text())


def test_compose_file_matches_the_specification(compose):
    if SHARED_SCHEMA.exists():
        assert SHARED_SCHEMA.read_bytes() == SCHEMA.read_bytes(), "tests/data/compose-spec.json differs from shared's"
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft7Validator(schema).validate(compose)  # raises with the path of the first violation
    # and the validator itself can fail: a misspelt key is refused
    bad = {**compose, "services": {**compose["services"], "api": {**compose["services"]["api"], "dependson": []}}}
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft7Validator(schema).validate(bad)


def test_the_api_waits_for_a_migrated_database_and_ray(compose):
    s = compose["services"]
    api = s["api"]
    assert api["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert api["depends_on"]["migrate"]["condition"] == "service_completed_successfully"
    assert s["migrate"]["command"] == ["hopper", "db", "upgrade"]
    assert "/health" in " ".join(api["healthcheck"]["test"])
    env = api["environment"]
    assert env["HOPPER_DATABASE_URL"].startswith("postgresql+psycopg://")
    assert env["RAY_ADDRESS"] == "ray-head:6379"
    assert s["ray-worker"]["command"][:2] == ["ray", "start"]
    assert (REPO / "Dockerfile").exists()


def test_one_ray_token_reaches_every_node_and_nothing_is_published_beyond_the_host(compose):
    s = compose["services"]
    for name in ("ray-head", "ray-worker", "runner"):  # the cluster's nodes and its driver (issue 28: only they)
        env = s[name]["environment"]
        assert env["RAY_AUTH_MODE"] == "token" and env["RAY_AUTH_TOKEN"].startswith("${RAY_AUTH_TOKEN:?"), name
    text = (REPO / "docker-compose.yml").read_text()
    assert "POSTGRES_PASSWORD: hopper" not in text and ":hopper@" not in text  # the password comes from .env
    for name, svc in s.items():
        for port in svc.get("ports", []):
            assert str(port).startswith("127.0.0.1:"), (name, port)
    example = (REPO / ".env.example").read_text()
    assert "RAY_AUTH_TOKEN=" in example and "POSTGRES_PASSWORD=" in example
    assert "name" not in compose  # Debian's docker-compose 1.29 refuses a top-level name


BIN = Path(sys.executable).parent
#: Ray's own variables the stack sets (Ray reads them: the address, its token authentication)
RAY_VARIABLES = {"RAY_ADDRESS", "RAY_AUTH_MODE", "RAY_AUTH_TOKEN"}
#: what the compose file itself interpolates (not the code's settings: ports and images)
COMPOSE_VARIABLES = {"API_PORT", "RAY_DASHBOARD_PORT", "HOPPER_IMAGE", "POSTGRES_IMAGE", "POSTGRES_PASSWORD"}


def _setting_names() -> set[str]:
    from service.settings import Settings

    return {f"HOPPER_{name.upper()}" for name in Settings.model_fields}


def test_every_variable_set_is_one_the_code_reads_and_the_example_lists_every_setting(compose):
    settings = _setting_names()
    for name, svc in compose["services"].items():
        for var in svc.get("environment", {}):
            if name == "postgres":
                assert var.startswith("POSTGRES_"), var  # the database image's own
            else:
                assert var in settings or var in RAY_VARIABLES, (name, var)
    example = (REPO / ".env.example").read_text()
    listed = set(re.findall(r"^#? ?([A-Z][A-Z0-9_]+)=", example, flags=re.M))
    assert settings <= listed, sorted(settings - listed)  # every setting, with its default
    assert listed <= settings | RAY_VARIABLES | COMPOSE_VARIABLES, sorted(listed - settings - RAY_VARIABLES -
                                                                          COMPOSE_VARIABLES)
    interpolated = set(re.findall(r"\$\{([A-Z_]+)", (REPO / "docker-compose.yml").read_text()))
    assert interpolated <= listed, sorted(interpolated - listed)  # .env.example names all it asks for


def test_every_service_command_is_a_real_invocation(compose):
    for name, svc in compose["services"].items():
        cmd = svc.get("command")
        if cmd is None:
            continue
        assert cmd[0] in ("hopper", "ray"), (name, cmd)
        r = subprocess.run([str(BIN / cmd[0]), *cmd[1:], "--help"], capture_output=True, text=True, timeout=120,
                           env={**os.environ, "RAY_AUTH_MODE": "token"})
        assert r.returncode == 0 and "Usage" in r.stdout, (name, r.stdout[-500:], r.stderr[-1500:])


def test_jobs_run_on_the_runner_and_the_api_needs_its_token(compose):
    s = compose["services"]
    assert s["runner"]["command"][:2] == ["hopper", "runner"] and "--join-cluster" in s["runner"]["command"]
    assert s["api"]["environment"]["HOPPER_RUN_JOBS"] == "false"  # one runner service, not one per API process
    assert "--workers" in s["api"]["command"]
    assert s["api"]["environment"]["HOPPER_API_TOKEN"].startswith("${HOPPER_API_TOKEN:?")
    head = s["ray-head"]
    assert [p.split(":")[-1] for p in head["ports"]] == ["8265"]  # the dashboard; never the GCS port 6379
    assert "\nUSER hopper\n" in (REPO / "Dockerfile").read_text()  # the image does not run as root
    assert "PIP_EXTRA_INDEX_URL" not in (REPO / "Dockerfile").read_text()  # no build argument baked into ENV
