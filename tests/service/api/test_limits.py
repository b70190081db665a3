"""Access, body size, requests in flight, unknown parameters, ids beyond the store's integers: what the API
answers to a careless or hostile client."""

import asyncio
import json
import re

import pytest

from service.api.client_limits import InFlightLimit


def test_without_a_token_everything_is_open(client):
    assert client.post("/jobs/optimise", json={"fixed_points": [[3, 1.5]], "grid": [2, 3]}).status_code == 202


def test_state_changing_routes_need_the_token(make_client):
    c = make_client(api_token="s3cret")
    body = {"fixed_points": [[3, 1.5]], "grid": [2, 3]}
    for headers in ({}, {"Authorization": "Bearer wrong"}, {"Authorization": "Basic s3cret"}):
        r = c.post("/jobs/optimise", json=body, headers=headers)
        assert r.status_code == 401 and r.headers["www-authenticate"].startswith("Bearer")
        assert "bearer token is required" in r.json()["detail"]
    ok = {"Authorization": "Bearer s3cret"}
    job = c.post("/jobs/optimise", json=body, headers=ok).json()["job_id"]
    for method, path in (("post", f"/jobs/{job}/cancel"), ("delete", f"/jobs/{job}"), ("post", "/jobs/train")):
        assert c.request(method, path, json={} if path.endswith("train") else None).status_code == 401
    assert c.post(f"/jobs/{job}/cancel", headers=ok).json()["status"] == "cancelled"
    assert c.delete(f"/jobs/{job}", headers=ok).status_code == 200
    # reads and plans stay open
    assert c.get("/jobs").status_code == 200 and c.get("/samples").status_code == 200
    assert c.post("/plan", json={"start": [2, 1.3], "goal": [5, 1.3]}).status_code == 503  # open; no policy yet
    # the document says so
    ops = c.get("/openapi.json").json()["paths"]
    assert ops["/jobs/optimise"]["post"]["security"] == [{"HTTPBearer": []}]
    assert {} in ops["/samples"]["get"]["security"]


def test_a_state_change_another_sites_page_makes_a_browser_send_is_refused(make_client):
    # an open server (no token): a form on evil.example posted to /jobs/1/cancel must not cancel job 1
    c = make_client()
    job = c.post("/jobs/optimise", json={"fixed_points": [[3, 1.5]], "grid": [2, 3]}).json()["job_id"]
    for cross in ({"Origin": "http://evil.example"}, {"Sec-Fetch-Site": "cross-site"}, {"Sec-Fetch-Site": "same-site"},
                  {"Origin": "null"}):
        r = c.post(f"/jobs/{job}/cancel", headers=cross)
        assert r.status_code == 403 and "cross-site" in r.json()["detail"], cross
    assert c.get(f"/jobs/{job}").json()["status"] == "queued"  # nothing changed
    # the server's own pages (same origin), and clients that are not browsers (no such headers), may
    same = {"Origin": "http://testserver", "Sec-Fetch-Site": "same-origin"}
    assert c.post(f"/jobs/{job}/cancel", headers=same).json()["status"] == "cancelled"
    assert c.delete(f"/jobs/{job}").status_code == 200
    # reads are not state changes: another site may link to them
    assert c.get("/jobs", headers={"Sec-Fetch-Site": "cross-site"}).status_code == 200


def test_the_pages_session_cookie_changes_state_only_with_its_csrf_header(make_client):
    from service.api.sessions import csrf_token, session_value

    c = make_client(api_token="s3cret")
    settings = c.app.state.settings
    body = {"fixed_points": [[3, 1.5]], "grid": [2, 3]}
    c.cookies.set("hopper_session", "forged")
    assert c.post("/jobs/optimise", json=body).status_code == 401
    c.cookies.set("hopper_session", session_value(settings))
    r = c.post("/jobs/optimise", json=body)
    assert r.status_code == 403 and "CSRF" in r.json()["detail"]
    assert c.post("/jobs/optimise", json=body, headers={"x-csrf-token": "0" * 64}).status_code == 403
    assert c.post("/jobs/optimise", json=body, headers={"x-csrf-token": csrf_token(settings)}).status_code == 202
    # the cookie is derived from the token, not the token; another token makes other values
    assert "s3cret" not in session_value(settings) + csrf_token(settings)
    assert session_value(make_client(api_token="other").app.state.settings) != session_value(settings)
    # logging in: the right token only, from this origin
    c.cookies.clear()
    assert c.post("/ui/session", json={"token": "nope"}).status_code == 401
    assert c.post("/ui/session", json={"token": "s3cret"}, headers={"Origin": "http://evil.example"}).status_code == 403
    r = c.post("/ui/session", json={"token": "s3cret"})
    assert r.status_code == 200 and "httponly" in r.headers["set-cookie"].lower()
    assert "samesite=strict" in r.headers["set-cookie"].lower()


#: The writes open to a client without the token (reads-level, HOPPER_API_TOKEN_READS): a plan and a robot's
#: control compute and log, but change nothing of anyone else's.
OPEN_WRITES = {("post", "/plan"), ("post", "/control")}


def test_every_state_changing_operation_of_the_document_needs_the_token(make_client):
    # derived from the app's own document: a write route added later is covered without touching this test
    c = make_client(api_token="s3cret")
    operations = {(m, path) for path, item in c.get("/openapi.json").json()["paths"].items()
                  for m in item if m in ("post", "put", "patch", "delete")}
    assert OPEN_WRITES <= operations and len(operations - OPEN_WRITES) >= 8  # the jobs', executions', benchmarks'
    open_server = make_client()  # no token set: another site's page is refused all the same (CSRF)
    for method, path in sorted(operations - OPEN_WRITES):
        url = re.sub(r"\{[^}]+\}", "1", path)
        r = c.request(method, url, json={})
        assert r.status_code == 401, f"{method.upper()} {path} without the token: {r.status_code} {r.text[:200]}"
        r = open_server.request(method, url, json={}, headers={"Sec-Fetch-Site": "cross-site"})
        assert r.status_code == 403 and "CSRF" in r.json()["detail"], f"{method.upper()} {path}: {r.status_code}"


def test_reads_can_need_the_token_too(make_client):
    c = make_client(api_token="s3cret", api_token_reads=True)
    assert c.get("/jobs").status_code == 401 and c.post("/plan", json={}).status_code == 401
    assert c.get("/jobs", headers={"Authorization": "Bearer s3cret"}).status_code == 200
    assert c.get("/health").status_code == 200  # compose healthchecks carry no token


def test_a_body_over_the_limit_is_413(make_client):
    c = make_client(max_body_bytes=4096)
    big = json.dumps({"fixed_points": [[3.0, 1.5]] * 400})
    assert len(big) > 4096
    r = c.post("/jobs/optimise", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and "larger than 4,096 bytes" in r.json()["detail"]

    def chunks():  # no Content-Length: the body is counted as it arrives
        for i in range(0, len(big), 1000):
            yield big[i:i + 1000].encode()

    r = c.post("/jobs/optimise", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413
    assert c.get("/jobs").json()["total"] == 0  # nothing was created


@pytest.mark.parametrize("chunked", [False, True])
def test_a_body_of_exactly_the_limit_is_taken_and_one_byte_more_is_413(make_client, chunked):
    c = make_client(max_body_bytes=4096)
    body = json.dumps({"fixed_points": [[3, 1.5]], "grid": [2, 3]})
    for size, status in ((4096, 202), (4097, 413)):
        padded = (body + " " * (size - len(body))).encode()  # trailing blanks: still the same JSON
        assert len(padded) == size
        content = iter([padded[:2000], padded[2000:]]) if chunked else padded  # no Content-Length when chunked
        r = c.post("/jobs/optimise", content=content, headers={"content-type": "application/json"})
        assert r.status_code == status, f"a body of {size} bytes (limit 4096) got {r.status_code}: {r.text[:200]}"


def test_too_many_requests_in_flight_get_503_at_once():
    release = asyncio.Event()

    async def slow_app(scope, receive, send):
        await release.wait()
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    limit = InFlightLimit(slow_app, limit=2)

    async def call(path="/plan"):
        sent = []

        async def send(m):
            sent.append(m)

        async def receive():
            return {"type": "http.request", "body": b""}

        await limit({"type": "http", "path": path, "headers": []}, receive, send)
        return sent[0]["status"], dict(sent[0]["headers"])

    async def main():
        first = [asyncio.create_task(call()) for _ in range(2)]
        await asyncio.sleep(0.01)
        status, headers = await call()  # the third, while two are served
        health = asyncio.create_task(call("/health"))
        await asyncio.sleep(0.01)
        release.set()
        return status, headers, [await t for t in first], await health

    status, headers, first, health = asyncio.run(main())
    assert status == 503 and headers[b"retry-after"] == b"1"
    assert [s for s, _ in first] == [200, 200] and health[0] == 200 and limit.in_flight == 0


@pytest.mark.parametrize("path,params,name", [
    ("/samples", {"fixed_speed": 3.5}, "fixed_speed"),  # (fixed_xdot, the example, is a filter now)
    ("/jobs", {"state": "running"}, "state"),
    ("/samples.csv", {"jobid": 1}, "jobid"),
    ("/fixed-points", {"limit": 5, "colour": 1}, "colour"),
    ("/plans", {"page": 2}, "page"),
])
def test_unknown_query_parameters_are_422_naming_them(client, path, params, name):
    r = client.get(path, params=params)
    assert r.status_code == 422
    assert any(e["loc"] == ["query", name] and "Extra inputs are not permitted" in e["msg"] for e in r.json()["detail"])


@pytest.mark.parametrize("path", ["/samples?job_id=-45415981088410930511872", "/samples?fixed_point_id=99999999999999999999",
                                  "/fixed-points?job_id=18446744073709551616", "/samples.csv?job_id=9223372036854775808",
                                  "/jobs/99999999999999999999", "/plans/18446744073709551617/figure.png",
                                  # beyond Postgres' 32-bit INTEGER ids, inside SQLite's 64-bit ones
                                  "/jobs/2147483648", "/samples?job_id=9223372036854775806",
                                  "/executions/4294967296", "/policies/2147483648"])
def test_ids_beyond_the_stores_integers_are_refused_not_a_500(client, path):
    assert client.get(path).status_code in (404, 422)


def test_unknown_ids_are_404_not_an_empty_200(client):
    assert client.get("/samples.csv", params={"job_id": 7}).status_code == 404
    assert client.get("/samples", params={"fixed_point_id": 7}).status_code == 404
    assert client.post("/jobs/7/cancel").status_code == 404
    assert client.delete("/jobs/7").status_code == 404


@pytest.mark.parametrize("path", ["/health?x=1", "/jobs/1?verbose=1", "/plans/1?include_trees=1", "/policies?all=1",
                                  "/policies/latest?id=3", "/executions/1?trial=2"])
def test_unknown_query_parameters_are_422_on_every_route(client, path):
    r = client.get(path)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][0] == "query"
