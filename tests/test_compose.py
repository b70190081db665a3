"""docker-compose.yml is valid against the Compose specification's schema (no Docker engine runs here)."""

import json

import jsonschema
import pytest
import yaml

from tests.conftest import REPO, SHARED_REFERENCE

SCHEMA = SHARED_REFERENCE.parent / "schemas" / "compose-spec.json"


@pytest.fixture(scope="module")
def compose():
    return yaml.safe_load((REPO / "docker-compose.yml").read_text())


def test_compose_file_matches_the_specification(compose):
    if not SCHEMA.exists():
        pytest.skip(f"{SCHEMA} not present on this machine")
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
    for name in ("ray-head", "ray-worker", "api", "migrate"):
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
