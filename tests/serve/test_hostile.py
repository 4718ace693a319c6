"""What a hostile client or a failing servers' process does to amble serve: 4xx answers, a loop that ends cleanly."""

from __future__ import annotations

from fastapi.testclient import TestClient

import runtime
from runtime.serve.api import MAX_BODY_BYTES, app
from runtime.serve.loop_side import in_process


def _client() -> tuple[TestClient, runtime.Runtime]:
    rt = runtime.build("neutral", 2, seed=7, rate_hz=30, backend="record").open()
    control, _ = in_process(rt, "record", answer_timeout_s=0.05)
    return TestClient(app(control)), rt


def test_an_agent_asked_for_in_the_query_is_named_as_the_query_field() -> None:
    client, rt = _client()
    r = client.get("/api/state", params={"agent": 5})
    assert r.status_code == 422
    (problem,) = r.json()["detail"]
    assert problem["loc"] == ["query", "agent"] and "agents 0..1" in problem["msg"]
    rt.close()


def test_a_huge_body_is_refused_before_it_is_read() -> None:
    client, rt = _client()
    body = b'{"action": "' + b"a" * MAX_BODY_BYTES + b'"}'
    r = client.post("/api/agents/0/plan", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 413 and str(MAX_BODY_BYTES) in r.json()["detail"]
    rt.close()
