"""Issue 28's Low findings over the API: a job's provenance shown to anonymous readers, and the
default allowed Host names (the tests' own is configured in tests/conftest.py)."""

import platform

import pytest

from db.records import JobKind
from service.provenance import provenance
from service.settings import Settings

TOKEN = "u7Yq3vN1-kR8sW2xZp4LmT6bH9cJdFeG"
BEARER = {"Authorization": f"Bearer {TOKEN}"}
MACHINE = ("host", "python", "platform", "commit")


def _job(client) -> int:
    store = client.app.state.context.store
    job = store.jobs.create(kind=JobKind.OPTIMISE, parameters={}, n_total=1, provenance=provenance())
    assert store.jobs.claim(job.id, runner=f"{platform.node()}/1234")
    return job.id


def test_anonymous_readers_see_no_machine_in_a_jobs_provenance(make_client):
    c = make_client(api_token=TOKEN)
    job = _job(c)
    for seen in (c.get(f"/jobs/{job}").json(), c.get("/jobs").json()["items"][0]):
        assert seen["provenance"] == {"version": provenance()["version"]} and seen["runner"] is None
    page = c.get(f"/ui/jobs/{job}").text
    assert f"hopper-rrt {provenance()['version']}" in page and platform.node() not in page
    assert platform.python_version() not in page
    full = c.get(f"/jobs/{job}", headers=BEARER).json()
    assert full["provenance"] == provenance() and set(MACHINE) <= set(full["provenance"])
    assert full["runner"] == f"{platform.node()}/1234"
    assert c.get("/jobs", headers=BEARER).json()["items"][0]["provenance"] == provenance()
    assert platform.node() in c.get(f"/ui/jobs/{job}", headers=BEARER).text


def test_without_a_token_every_reader_sees_the_whole_provenance(make_client):
    c = make_client()
    job = _job(c)
    assert c.get(f"/jobs/{job}").json()["provenance"] == provenance()
    assert platform.node() in c.get(f"/ui/jobs/{job}").text


def test_the_test_clients_host_is_not_allowed_by_default(monkeypatch, make_client):
    monkeypatch.delenv("HOPPER_ALLOWED_HOSTS")
    assert Settings().allowed_hosts == ["localhost", "127.0.0.1"]
    c = make_client(allowed_hosts=Settings().allowed_hosts)
    assert c.get("/health").status_code == 400  # TestClient's Host: testserver
    assert c.get("/health", headers={"Host": "localhost:8000"}).status_code == 200
