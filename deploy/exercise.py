"""What `make deploy-test` asks of the stack through its API, with the host's Python alone (no
packages): an optimisation job, a training job on it, a plan with the new policy."""

from __future__ import annotations

import json
import os
import time
import urllib.error
import urllib.request

BASE = os.environ["STACK_URL"]
TOKEN = os.environ["STACK_TOKEN"]


def call(method: str, path: str, body: dict | None = None, token: bool = False) -> tuple[int, dict]:
    req = urllib.request.Request(BASE + path, method=method, data=json.dumps(body).encode() if body else None,
                                 headers={"Content-Type": "application/json",
                                          **({"Authorization": f"Bearer {TOKEN}"} if token else {})})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read() or b"null")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"null")


def wait_job(job_id: int, timeout: float = 900) -> dict:
    t0 = time.time()
    while time.time() - t0 < timeout:
        _, job = call("GET", f"/jobs/{job_id}")
        if job["status"] not in ("queued", "running"):
            return job
        time.sleep(1)
    raise SystemExit(f"job {job_id} did not finish in {timeout} s")


def main() -> None:
    small = {"fixed_points": [[2.0, 1.3], [3.0, 1.3], [4.0, 1.3]], "grid": [3, 9]}
    code, _ = call("POST", "/jobs/optimise", small)
    assert code == 401, f"a write without the token got {code}"
    t = time.time()
    code, job = call("POST", "/jobs/optimise", small, token=True)
    assert code == 202, (code, job)
    done = wait_job(job["job_id"])
    assert done["status"] == "completed" and done["n_done"] == 81, done
    _, page = call("GET", f"/samples?job_id={job['job_id']}&limit=100")
    nodes = sorted({r["worker"].split("/")[0] for r in page["items"]})
    print(f"optimisation job {job['job_id']}: {done['n_done']} rows in {time.time() - t:.0f} s, from {nodes}")
    t = time.time()
    code, train = call("POST", "/jobs/train", {"epochs": 300, "ensemble": 1}, token=True)
    assert code == 202, (code, train)
    trained = wait_job(train["job_id"])
    assert trained["status"] == "completed", trained
    _, policy = call("GET", "/policies/latest")
    print(f"training job {train['job_id']}: policy {policy['id']} in {time.time() - t:.0f} s")
    code, plan = call("POST", "/plan", {"start": [2.0, 1.3], "goal": [4.0, 1.3], "seed": 1})
    assert code == 200 and plan["policy_id"] == policy["id"], (code, plan)
    print(f"plan {plan['id']}: {plan['status']}, {len(plan['steps'])} steps")


if __name__ == "__main__":
    main()
