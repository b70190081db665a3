"""Every number in every request body is a JSON number: `true` (which pydantic's lax mode reads as 1) and "3"
are refused with a 422 naming the field, on every operation the OpenAPI document gives a JSON body. Derived from
the document, so an operation added later is covered (the fuzzer found POST /jobs/funnels taking {"c": true})."""

from __future__ import annotations

import pytest


def _resolve(doc, schema):
    while "$ref" in schema:
        schema = doc["components"]["schemas"][schema["$ref"].rsplit("/", 1)[1]]
    return schema


def _members(doc, schema):
    """The object schemas a body may be (a union's members, or the one)."""
    schema = _resolve(doc, schema)
    alts = schema.get("oneOf") or schema.get("anyOf")
    return [m for a in alts for m in _members(doc, a)] if alts else [schema]


def _is_number(doc, prop) -> bool:
    prop = _resolve(doc, prop)
    kinds = [_resolve(doc, a).get("type") for a in prop.get("anyOf", [prop])]
    return any(k in ("number", "integer") for k in kinds) and "boolean" not in kinds and "string" not in kinds


def number_fields(doc):
    """(method, path, member's planner or None, field) of every top-level number of every JSON body."""
    out = []
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            body = op.get("requestBody", {}).get("content", {}).get("application/json")
            if not body:
                continue
            for member in _members(doc, body["schema"]):
                tag = member.get("properties", {}).get("planner", {}).get("const")
                out += [(method.upper(), path, tag, name) for name, prop in member.get("properties", {}).items()
                        if _is_number(doc, prop)]
    return out


def test_every_number_of_every_body_refuses_true_and_text(client):
    doc = client.get("/openapi.json").json()
    fields = number_fields(doc)
    assert {("POST", "/jobs/funnels", None, "c"), ("POST", "/benchmarks", None, "time_budget_ms")} <= set(fields)
    wrong = []
    for method, path, tag, name in fields:
        url = path.replace("{plan_id}", "1").replace("{job_id}", "1").replace("{policy_id}", "1")
        for value in (True, "3"):
            body = {name: value} | ({"planner": tag} if tag else {})
            r = client.request(method, url, json=body)
            named = r.status_code == 422 and name in str(r.json()["detail"])
            if not named:
                wrong.append((method, path, tag, name, value, r.status_code, r.text[:200]))
    assert wrong == []
