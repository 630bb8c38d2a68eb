"""Schemathesis against the service's own /openapi.json on a real uvicorn: every generated
request, valid or not, gets an answer below 500 (bounded examples, fixed seed)."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, given, seed, settings

from tests.servers import start_server, stop_server

EXAMPLES_PER_OPERATION = 60
LIMITS = {"PLANNER_WORKERS": "1", "PLANNER_ACCESS__RATE_LIMIT_PER_S": "0",
          "PLANNER_LIMITS__MAX_POPULATION": "20", "PLANNER_LIMITS__MAX_ITERATIONS": "20",
          "PLANNER_LIMITS__MAX_OBSTACLES": "20", "PLANNER_LIMITS__MAX_NODES": "6",
          "PLANNER_LIMITS__MAX_SAMPLES_PER_SEGMENT": "10", "PLANNER_JOBS__SYNC_TIME_LIMIT_S": "5",
          "PLANNER_JOBS__MAX_JOB_TIME_S": "5", "PLANNER_JOBS__MAX_QUEUE": "4"}


@pytest.fixture(scope="module")
def server():
    live = start_server(**LIMITS)
    yield live
    stop_server(live)


@dataclass
class Tally:
    tried: int = 0
    server_errors: list[tuple] = field(default_factory=list)
    statuses: Counter = field(default_factory=Counter)


def body_of(kwargs: dict) -> bytes | None:
    if "json" in kwargs:
        return json.dumps(kwargs["json"]).encode()
    data = kwargs.get("data")
    return data.encode() if isinstance(data, str) else data


def exercise(op, http: httpx.Client, url: str, tally: Tally) -> None:
    """Send ``EXAMPLES_PER_OPERATION`` generated requests of ``op`` and tally 5xx answers."""

    @seed(13)
    @settings(max_examples=EXAMPLES_PER_OPERATION, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(case=op.as_strategy())
    def check(case) -> None:
        kwargs = case.as_transport_kwargs(base_url=url)
        with http.stream(kwargs["method"], kwargs["url"], headers=kwargs.get("headers"),
                         params=kwargs.get("params"), content=body_of(kwargs)) as r:
            # An event stream (GET /v1/events) stays open: its status is the answer.
            if not r.headers.get("content-type", "").startswith("text/event-stream"):
                r.read()
        tally.tried += 1
        tally.statuses[r.status_code] += 1
        if r.status_code >= 500:
            tally.server_errors.append((op.method, op.path, r.status_code, r.text[:300]))

    check()


def test_no_generated_request_gets_a_server_error(server):
    spec = httpx.get(f"{server.url}/openapi.json").json()
    ops = [r.ok() for r in schemathesis.openapi.from_dict(spec).get_all_operations()]
    assert {op.path for op in ops} >= {"/v1/plan", "/v1/jobs", "/v1/jobs/{job_id}"}
    tally = Tally()
    with httpx.Client(timeout=30) as http:
        for op in ops:
            exercise(op, http, server.url, tally)
    statuses = dict(sorted(tally.statuses.items()))
    print(f"\nschemathesis: {tally.tried} requests over {len(ops)} operations, "
          f"{len(tally.server_errors)} answered 5xx; statuses {statuses}")
    assert tally.tried >= len(ops) * 5
    assert not tally.server_errors, tally.server_errors[:5]
