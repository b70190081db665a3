"""The deployment's secrets: each compose service holds only the ones it uses, and .env (where they
live) never enters the image's build context."""

from __future__ import annotations

from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
#: what each secret's presence in an environment looks like
SECRETS = {"the database's password": "${POSTGRES_PASSWORD", "the API's token": "${HOPPER_API_TOKEN",
           "Ray's token": "${RAY_AUTH_TOKEN"}
NEEDS = {"postgres": {"the database's password"}, "migrate": {"the database's password"},
         "ray-head": {"Ray's token"}, "ray-worker": {"Ray's token"},
         "runner": {"the database's password", "Ray's token"}, "api": {"the database's password", "the API's token"}}


def test_each_compose_service_holds_only_its_secrets():
    services = yaml.safe_load((REPO / "docker-compose.yml").read_text())["services"]
    assert set(services) == set(NEEDS)
    for name, svc in services.items():
        env = " ".join(str(v) for v in (svc.get("environment") or {}).values())
        held = {what for what, marker in SECRETS.items() if marker in env}
        assert held == NEEDS[name], (name, held)
    url = services["runner"]["environment"]["HOPPER_DATABASE_URL"]
    assert url.startswith("postgresql+psycopg://hopper:${POSTGRES_PASSWORD:?") and url.endswith("@postgres:5432/hopper")


def test_the_env_file_never_enters_the_build_context():
    ignored = [line.strip() for line in (REPO / ".dockerignore").read_text().splitlines()]
    assert ".env" in ignored and "!.env.example" in ignored
