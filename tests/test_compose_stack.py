"""The compose stack's services run as local processes, with the compose file's own commands and
environment (only the addresses and the secrets differ): the real Postgres server, `migrate`, a Ray
head and a Ray worker, the runner, and the API with 2 workers; then a job, a policy and a plan made
through the API with the token, as a user of the stack would. (`make deploy-test` runs the same
stack in Docker.)"""

from __future__ import annotations

import os
import secrets
import subprocess
import time

import httpx
import pytest
import yaml

from tests.conftest import REPO
from tests.pgcluster import free_port
from tests.raynodes import BIN, node_ip, ray_nodes, stop_group


def _argv(command: list[str], **replace: str) -> list[str]:
    """A service's command with some of its `--flag=value` options given other values."""
    out = []
    for arg in command:
        flag = arg.split("=", 1)[0]
        out.append(f"{flag}={replace[flag]}" if flag in replace and "=" in arg else arg)
    return out


def _wait(fn, what: str, timeout: float = 300.0, every: float = 0.5):
    deadline = time.time() + timeout
    while time.time() < deadline:
        out = fn()
        if out:
            return out
        time.sleep(every)
    raise AssertionError(f"{what}: not within {timeout} s")


@pytest.mark.slow
def test_the_compose_services_as_local_processes_make_a_job_a_policy_and_a_plan(pg_database):
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    s = compose["services"]
    api_token, ray_token = secrets.token_urlsafe(24), secrets.token_hex(32)
    ray_port, api_port = free_port(), free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "RAY_ADDRESS")}
    stack_env = dict(compose["x-hopper-env"])  # the block every hopper service shares, then each one's secrets
    secrets_of = {"migrate": {"HOPPER_DATABASE_URL"}, "ray-head": {"RAY_AUTH_TOKEN"}, "ray-worker": {"RAY_AUTH_TOKEN"},
                  "runner": {"HOPPER_DATABASE_URL", "RAY_AUTH_TOKEN"}, "api": {"HOPPER_DATABASE_URL", "HOPPER_API_TOKEN"}}
    for name, own in secrets_of.items():
        service_env = s[name]["environment"]
        assert {k: v for k, v in service_env.items() if k in stack_env} == stack_env, name
        assert set(service_env) - set(stack_env) == own, name
    stack_env.update(HOPPER_DATABASE_URL=pg_database, RAY_ADDRESS=f"{node_ip()}:{ray_port}", RAY_AUTH_TOKEN=ray_token,
                     HOPPER_API_TOKEN=api_token, HOPPER_CHECKPOINT_DIR=str(REPO / ".pytest_cache" / "stack-ck"),
                     HOPPER_JOB_POLL_SECONDS="0.3")
    env.update(stack_env)

    migrate = subprocess.run([str(BIN / a) if i == 0 else a for i, a in enumerate(s["migrate"]["command"])],
                             env=env, capture_output=True, text=True, timeout=120)
    assert migrate.returncode == 0, migrate.stderr[-2000:]
    # (the venv's Ray has no dashboard: ray[default] is the image's; here it is left out)
    head = _argv(s["ray-head"]["command"][1:], **{"--port": str(ray_port)})
    head = [a for a in head if not a.startswith("--dashboard-host")] + ["--include-dashboard=false",
                                                                        "--disable-usage-stats"]
    worker = [a for a in s["ray-worker"]["command"][1:] if not a.startswith("--address")] + ["--disable-usage-stats"]
    assert head[:2] == ["start", "--head"] and worker[0] == "start"
    procs = []
    with ray_nodes(env, head, [worker], ray_port):
        try:
            # (here the head runs on this machine, which is a node already: no --join-cluster, whose
            # `ray stop` at exit would stop every Ray process of the machine)
            runner_cmd = [a for a in s["runner"]["command"] if a != "--join-cluster"]
            api_cmd = list(s["api"]["command"])
            api_cmd = [a if a not in ("0.0.0.0", "8000") else {"0.0.0.0": "127.0.0.1", "8000": str(api_port)}[a]
                       for a in api_cmd]
            for cmd in (runner_cmd, api_cmd):
                procs.append(subprocess.Popen([str(BIN / cmd[0]), *cmd[1:]], env=env, start_new_session=True,
                                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
            base = f"http://127.0.0.1:{api_port}"

            def healthy():
                try:
                    return httpx.get(f"{base}/health", timeout=2).status_code == 200
                except httpx.TransportError:
                    assert procs[1].poll() is None, procs[1].stderr.read()[-2000:]
                    return False

            _wait(healthy, "the API's /health")
            auth = {"Authorization": f"Bearer {api_token}"}
            with httpx.Client(base_url=base, timeout=60) as c:
                small = {"fixed_points": [[2.0, 1.3], [3.0, 1.3], [4.0, 1.3]], "grid": [3, 9]}
                assert c.post("/jobs/optimise", json=small).status_code == 401  # the token is asked for
                job = c.post("/jobs/optimise", json=small, headers=auth).json()

                def finished(jid):
                    j = c.get(f"/jobs/{jid}").json()
                    return j if j["status"] not in ("queued", "running") else None

                done = _wait(lambda: finished(job["job_id"]), "the optimisation job")
                assert done["status"] == "completed" and done["n_done"] == 81, done
                workers = {r["worker"].split("/")[1] for r in
                           c.get("/samples", params={"job_id": job["job_id"], "limit": 100}).json()["items"]}
                assert len(workers) == 1  # the worker node solved; the head has no CPUs to give
                # (no funnels job after it: it would run beside the plan below, which would compose its c* or not
                # depending on which ended first; the REST funnels chain is tests/service/api/routes/test_funnels_jobs.py's)
                train = c.post("/jobs/train", json={"epochs": 200, "ensemble": 1, "verify_funnels": False},
                               headers=auth).json()
                trained = _wait(lambda: finished(train["job_id"]), "the training job")
                assert trained["status"] == "completed", trained
                policy = c.get("/policies/latest").json()
                assert policy["train_job_id"] == train["job_id"]
                # between two of the job's fixed points, with room to grow (the stack's only plan: it must be found)
                plan = c.post("/plan", json={"start": [2.0, 1.3], "goal": [4.0, 1.3], "seed": 1, "max_nodes": 5000,
                                             "time_budget_ms": 10000}).json()
                assert plan["policy_id"] == policy["id"] and plan["status"] == "found", plan
                stats = c.get("/stats").json()
                assert stats["plans"] == 1 and stats["policies"] == 1, stats
            check = subprocess.run([str(BIN / "hopper"), "db", "check"], env=env, capture_output=True, text=True,
                                   timeout=300)
            assert check.returncode == 0, check.stdout[-2000:] + check.stderr[-2000:]
        finally:
            for p in procs:
                stop_group(p, timeout=30)
