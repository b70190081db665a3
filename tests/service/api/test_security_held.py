"""What held in issue 28's read-through, each kept by a test here unless one elsewhere already keeps it
(deep JSON and ids: test_resources.py; Host headers: test_resources.py; cross-site writes, anonymous
writes, the CSRF header: test_limits.py; the tree cap and GIFs: test_resources.py; the CSP of /ui:
tests/service/ui/test_security.py; bodies over the limit, chunked too: test_limits.py; hopper serve
without a token: tests/service/cli/test_serve.py)."""

from __future__ import annotations

import csv
import io
import pickle

import numpy as np
import pytest

from tests.helpers import store_paper_table
from tests.service.api.test_security_stalls import serving, status_line, stall
from workers.policy import CheckpointError, load_checkpoint, to_checkpoint


def test_the_logins_next_never_leaves_the_dashboard(client):
    for target in ("https://evil.example/", "//evil.example/ui", "/\\evil.example", "javascript:alert(1)"):
        page = client.get("/ui/login", params={"next": target})
        assert page.status_code == 200 and "evil.example" not in page.text and "javascript:" not in page.text


@pytest.mark.parametrize("path", ["/static/../settings.py", "/static/%2e%2e/app.py", "/static/..%2fapp.py",
                                  "/static/swagger-ui/../../app.py", "/static/%2e%2e/%2e%2e/settings.py"])
def test_no_file_outside_static_is_served(client, path):
    r = client.get(path)
    assert r.status_code in (404, 400) and "create_app" not in r.text and "class Settings" not in r.text


def test_swagger_ignores_a_url_in_its_query(client):
    r = client.get("/docs", params={"url": "https://evil.example/openapi.json"})
    if r.status_code == 422:  # refused as an unknown parameter: a JSON error, no page that could load it
        assert r.headers["content-type"] == "application/json" and r.json()["detail"][0]["loc"] == ["query", "url"]
    else:
        assert "evil.example" not in r.text  # ignored: the page loads this server's document only
    assert "/openapi.json" in client.get("/docs").text


def test_csv_exports_hold_no_text_cell_a_spreadsheet_would_run(client):
    store = client.app.state.context.store
    job_id = store_paper_table(store)
    # a text cell that a spreadsheet would run: a solver message and a worker name that start a formula
    row = store.samples.page(limit=1)[0]
    store.samples.upsert(job_id=job_id, fixed_point_id=row.fixed_point_id, rows=[{
        **{k: getattr(row, k) for k in ("ic_index", "level", "angle_index", "xdot", "y", "theta", "p_c", "p_r",
                                        "next_xdot", "next_y", "v_k", "v_next", "step_mcot", "feasible", "status",
                                        "nit", "nfev", "solve_time")},
        "message": '=HYPERLINK("http://example.invalid","x")', "worker": "@SUM(1+1)"}])
    rows = list(csv.reader(io.StringIO(client.get("/samples.csv").text)))
    assert len(rows) == 736
    header = rows[0]
    text_columns = {"status", "message", "worker"}
    assert text_columns <= set(header)
    for row in rows[1:]:
        for name, cell in zip(header, row):
            if name in text_columns:
                assert not cell.startswith(("=", "+", "-", "@", "\t", "\r")), (name, cell)
            else:
                assert cell in ("", "true", "false") or np.isfinite(float(cell)), (name, cell)  # numbers only
    cells = {c for row in rows[1:] for c in row}
    assert '\'=HYPERLINK("http://example.invalid","x")' in cells and "'@SUM(1+1)" in cells  # kept, quoted


def test_conflicting_length_headers_are_400(db_url, tmp_path):
    from service.settings import Settings

    settings = Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False)
    both = (b"POST /jobs/optimise HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 5\r\n"
            b"Transfer-Encoding: chunked\r\n\r\n0\r\n\r\n")
    two = b"POST /jobs/optimise HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 5\r\nContent-Length: 7\r\n\r\n{}"
    with serving(settings) as port:
        for request in (both, two):
            s = stall(port, request)
            try:
                assert status_line(s, timeout=30.0) == b"HTTP/1.1 400 Bad Request"
            finally:
                s.close()


class _Runs:
    """A pickle that would create a file when unpickled."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (str(self.path), "w"))


def test_a_crafted_checkpoint_is_refused_and_nothing_is_unpickled(tmp_path):
    trap = tmp_path / "unpickled"
    with pytest.raises(CheckpointError, match="not a readable safetensors file"):
        load_checkpoint(pickle.dumps(_Runs(trap)))
    assert not trap.exists()
    for path in ("/etc/passwd", "../../etc/passwd", str(tmp_path)):  # bytes are loaded, never a path
        with pytest.raises(CheckpointError):
            load_checkpoint(path.encode())


def test_a_policy_row_without_its_architecture_is_a_clear_refusal():
    weights = {"members.0.layers.0.weight": np.zeros((1, 2)), "members.0.layers.0.bias": np.zeros(1)}
    data = to_checkpoint(weights, {"normalisation": {"feature_mean": [0, 0], "feature_std": [1, 1], "s": [1, 1]},
                                   "bounds": {"lo": [0], "hi": [1]}})
    with pytest.raises(CheckpointError, match="architecture"):
        load_checkpoint(data)
