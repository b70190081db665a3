"""A real client generated from /openapi.json works: openapi-python-client (the generator most Python
users reach for) makes it without a warning, and a plan, a job submission and a page of samples go
through it against the app, with the bearer token."""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from service.api.app import create_app
from service.settings import Settings
from tests.helpers import store_paper_table
from tests.service.api.conftest import PLAN_CONFIG, serving

GENERATOR = shutil.which("openapi-python-client", path=str(Path(sys.executable).parent))
#: The generator's own options: no formatter run afterwards (ruff is not a dependency here), and the
#: figures' image types read as bytes (it knows application/octet-stream, not image/*).
CONFIG = "post_hooks: []\ncontent_type_overrides:\n  image/png: application/octet-stream\n  image/gif: application/octet-stream\n"
TOKEN = "generated-client-token"


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    assert GENERATOR, "openapi-python-client is a test dependency (pyproject.toml)"
    folder = tmp_path_factory.mktemp("client")
    doc = create_app(Settings(database_url="sqlite://", run_jobs=False, api_token=TOKEN)).openapi()
    (folder / "openapi.json").write_text(json.dumps(doc))
    (folder / "config.yml").write_text(CONFIG)
    out = subprocess.run([GENERATOR, "generate", "--path", "openapi.json", "--meta", "none", "--config", "config.yml",
                          "--output-path", "hopper_rrt_client"], cwd=folder, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "warning" not in (out.stdout + out.stderr).lower(), out.stdout + out.stderr
    sys.path.insert(0, str(folder))
    try:
        yield importlib.import_module("hopper_rrt_client")
    finally:
        sys.path.remove(str(folder))
        for name in [m for m in sys.modules if m.split(".")[0] == "hopper_rrt_client"]:
            del sys.modules[name]


@pytest.fixture
def server(db_url, tmp_path):
    """The app under uvicorn, with a policy and the paper's table stored."""
    from db.store import Store
    from workers.train import train_policy

    store = Store(db_url)
    store.migrate()
    job_id = store_paper_table(store)
    train_policy(store, config=PLAN_CONFIG, checkpoint_dir=tmp_path / "ck")
    store.close()
    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, api_token=TOKEN)
    with serving(settings) as base_url:
        yield base_url, job_id


def test_a_generated_client_plans_submits_and_pages(generated, server):
    base_url, job_id = server
    models = importlib.import_module("hopper_rrt_client.models")
    plans = importlib.import_module("hopper_rrt_client.api.plans.make_plan")
    figure = importlib.import_module("hopper_rrt_client.api.plans.plan_figure")
    submit = importlib.import_module("hopper_rrt_client.api.jobs.submit_optimise")
    samples = importlib.import_module("hopper_rrt_client.api.table.samples")
    with generated.AuthenticatedClient(base_url=base_url, token=TOKEN) as client:
        plan = plans.sync(client=client, body=models.RRTPlanRequest(start=[2.0, 1.3], goal=[5.0, 1.3], seed=0))
        assert isinstance(plan, models.PlanOutcome) and plan.found and plan.n_steps == len(plan.steps) > 0
        png = figure.sync_detailed(plan_id=plan.id, client=client)
        assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
        accepted = submit.sync(client=client, body=models.OptimiseJobRequest(fixed_points=[[3.0, 1.5]], grid=[2, 3]))
        assert isinstance(accepted, models.JobAccepted) and accepted.n_total == 6
        assert accepted.status == models.JobStatus.QUEUED
        page = samples.sync(client=client, job_id=job_id, limit=100, offset=700)
        assert isinstance(page, models.PageSampleRecord) and page.total == 735 and len(page.items) == 35
    with generated.Client(base_url=base_url) as anonymous:  # the token is what lets a write in
        refused = submit.sync_detailed(client=anonymous, body=models.OptimiseJobRequest(fixed_points=[[3.0, 1.5]]))
        assert refused.status_code == 401 and isinstance(refused.parsed, models.ErrorBody)
