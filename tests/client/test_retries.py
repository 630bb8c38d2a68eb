"""The client's retries against a scripted loopback server: Retry-After honoured (429 and
503, requests, submit_many's per-plan retry_after, the event feed), exponential backoff
without it, the retry limits, event streams re-armed alike by the sync and async
clients, and what as_completed reads after an ended event."""

from __future__ import annotations

import asyncio
import http.server
import json
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import pytest
from planner_client import AsyncPlannerClient, PlannerClient, PlannerError, StreamError

JOB = {"id": "j1", "status": "queued", "algorithm": "gwo-woa", "search": "2d",
       "created_at": "2025-01-01T00:00:00Z"}
PLAN = {"map": {"start": [1, 1], "goal": [9, 9]}}


@dataclass
class Answer:
    """One scripted answer: a status, headers and a JSON body; or, for an event stream,
    its events (id, event, and data if not {}), then an end: closed, or held open and
    silent."""

    status: int = 200
    headers: dict = field(default_factory=dict)
    body: object = None
    events: list[tuple] | None = None
    stall: bool = False


@dataclass
class Seen:
    at: float
    method: str
    path: str
    headers: dict
    body: object


class Script:
    """Answers per ``METHOD /path`` in order (the last one repeats), and every request seen."""

    def __init__(self, answers: dict[str, list[Answer]]) -> None:
        self.answers, self.seen = answers, []
        self.released = threading.Event()

    def next(self, key: str) -> Answer:
        queue = self.answers[key]
        return queue.pop(0) if len(queue) > 1 else queue[0]

    def times(self, key: str) -> list[float]:
        return [s.at for s in self.seen if f"{s.method} {s.path}" == key]


def handler(script: Script) -> type[http.server.BaseHTTPRequestHandler]:
    class Handler(http.server.BaseHTTPRequestHandler):
        def answer(self) -> None:
            length = int(self.headers.get("Content-Length") or 0)
            body = json.loads(self.rfile.read(length)) if length else None
            key = f"{self.command} {self.path}"
            script.seen.append(Seen(time.monotonic(), self.command, self.path,
                                    dict(self.headers), body))
            answer = script.next(key)
            if answer.events is not None:
                self.send_response(answer.status)
                self.send_header("Content-Type", "text/event-stream")
                self.end_headers()
                for event_id, event, *data in answer.events:
                    text = json.dumps(data[0]) if data else "{}"
                    self.wfile.write(f"id: {event_id}\nevent: {event}\ndata: {text}\n\n".encode())
                self.wfile.flush()
                if answer.stall:
                    script.released.wait(30)  # open and silent, as a stalled line
                return
            data = json.dumps(answer.body).encode()
            self.send_response(answer.status)
            for name, value in answer.headers.items():
                self.send_header(name, value)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

        do_GET = do_POST = answer  # noqa: N815 (http.server's naming)

        def log_message(self, *args: object) -> None:
            pass

    return Handler


@pytest.fixture
def serve() -> Iterator[Callable[[dict[str, list[Answer]]], tuple[str, Script]]]:
    servers = []

    def start(answers: dict[str, list[Answer]]) -> tuple[str, Script]:
        script = Script(answers)
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler(script))
        server.daemon_threads = True
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append((server, script))
        return f"http://127.0.0.1:{server.server_address[1]}", script

    yield start
    for server, script in servers:
        script.released.set()
        server.shutdown()
        server.server_close()


def busy(status: int, retry_after: str | None = None) -> Answer:
    headers = {} if retry_after is None else {"Retry-After": retry_after}
    return Answer(status, headers, {"status": status, "code": "QUEUE_FULL", "detail": "full"})


def run(kind: str, url: str, call: Callable, **options: object) -> object:
    """``call(client)`` with a sync or an async client of ``url``."""
    if kind == "sync":
        with PlannerClient(url, **options) as client:
            result = call(client)
            return list(result) if hasattr(result, "__next__") else result

    async def scenario() -> object:
        async with AsyncPlannerClient(url, **options) as client:
            result = call(client)
            if hasattr(result, "__aiter__"):
                return [item async for item in result]
            return await result

    return asyncio.run(scenario())


KINDS = ["sync", "async"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("status", [429, 503])
def test_retry_after_is_waited_out(serve, kind, status):
    # A backoff of 10 ms: only the server's Retry-After can make the client wait a second.
    url, script = serve({"POST /v1/jobs": [busy(status, "1"), Answer(201, body=JOB)]})
    job = run(kind, url, lambda c: c.submit(PLAN), backoff=0.01)
    assert job.id == "j1"
    first, second = script.times("POST /v1/jobs")
    assert 0.95 <= second - first < 2.0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(("retry_after", "backoff", "least", "most"), [
    (0.2, 0.01, 0.19, 0.6),  # the problem's millisecond wait, not the header's second
    (0.02, 0.3, 0.29, 0.8),  # but never less than the backoff
])
def test_the_problem_s_retry_after_is_waited_at_least_the_backoff(
        serve, kind, retry_after, backoff, least, most):
    refused = busy(429, "1")
    refused.body["retry_after"] = retry_after
    url, script = serve({"POST /v1/jobs": [refused, Answer(201, body=JOB)]})
    run(kind, url, lambda c: c.submit(PLAN), backoff=backoff)
    first, second = script.times("POST /v1/jobs")
    assert least <= second - first < most


@pytest.mark.parametrize("kind", KINDS)
def test_without_retry_after_the_backoff_doubles(serve, kind):
    url, script = serve({"POST /v1/jobs": [busy(503), busy(503), Answer(201, body=JOB)]})
    run(kind, url, lambda c: c.submit(PLAN), backoff=0.3)
    t = script.times("POST /v1/jobs")
    assert 0.28 <= t[1] - t[0] < 0.55 and 0.58 <= t[2] - t[1] < 0.9


@pytest.mark.parametrize("kind", KINDS)
def test_busy_answers_are_retried_retries_times_then_raised(serve, kind):
    url, script = serve({"POST /v1/jobs": [busy(429, "0")],
                         "GET /v1/jobs/j1": [Answer(404, body={"code": "JOB_NOT_FOUND"})]})
    with pytest.raises(PlannerError) as err:
        run(kind, url, lambda c: c.submit(PLAN), retries=2)
    assert err.value.status == 429 and err.value.code == "QUEUE_FULL"
    assert len(script.times("POST /v1/jobs")) == 3
    with pytest.raises(PlannerError):  # other errors are not retried
        run(kind, url, lambda c: c.get("j1"))
    assert len(script.times("GET /v1/jobs/j1")) == 1


@pytest.mark.parametrize("kind", KINDS)
def test_submit_many_resends_a_refused_plan_after_its_own_retry_after(serve, kind):
    refused = {"problem": {"status": 429, "code": "QUEUE_FULL", "detail": "full"},
               "retry_after": 0.7}
    url, script = serve({"POST /v1/jobs/batch": [
        Answer(200, body={"jobs": [{"job": JOB}, refused]}),
        Answer(200, body={"jobs": [{"job": {**JOB, "id": "j2"}}]})]})
    outcomes = run(kind, url, lambda c: c.submit_many([PLAN, {**PLAN, "seed": 2}]),
                   backoff=0.01)
    assert [o.id for o in outcomes] == ["j1", "j2"]
    first, second = (s for s in script.seen if s.path == "/v1/jobs/batch")
    assert len(second.body["jobs"]) == 1 and second.body["jobs"][0]["seed"] == 2
    assert 0.7 <= second.at - first.at < 1.5


@pytest.mark.parametrize("kind", KINDS)
def test_submit_many_gives_up_on_a_refused_plan_past_its_timeout(serve, kind):
    refused = {"problem": {"status": 429, "code": "QUEUE_FULL", "detail": "full"},
               "retry_after": 5}
    url, script = serve({"POST /v1/jobs/batch": [Answer(200, body={"jobs": [refused]})]})
    started = time.monotonic()
    (outcome,) = run(kind, url, lambda c: c.submit_many([PLAN], timeout=1))
    assert isinstance(outcome, PlannerError) and outcome.status == 429
    assert time.monotonic() - started < 1 and len(script.times("POST /v1/jobs/batch")) == 1


@pytest.mark.parametrize("kind", KINDS)
def test_as_completed_waits_out_the_feeds_retry_after(serve, kind):
    url, script = serve({"GET /v1/events?with_jobs=true": [busy(429, "1"), Answer(events=[])],
                         "GET /v1/jobs/j1": [Answer(body={**JOB, "status": "cancelled"})]})
    done = run(kind, url, lambda c: c.as_completed(["j1"], timeout=10), backoff=0.01)
    assert [j.id for j in done] == ["j1"]
    first, second = script.times("GET /v1/events?with_jobs=true")
    assert 0.95 <= second - first < 2.0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("sent", ["whole", "not ended", "plain"])
def test_as_completed_reads_a_job_only_when_its_ended_event_does_not_bring_it(serve, kind,
                                                                               sent):
    """A service that sends the job whole with its ended event saves the read; one that
    sends the plain event (an older service, or a job no longer kept), or a job not
    shown ended, is read."""
    ended = {**JOB, "status": "succeeded", "finished_at": "2025-01-01T00:00:01Z"}
    data = {"id": "j1", "status": "succeeded", "feasible": None, "length": None,
            "error_code": None}
    if sent != "plain":
        data["job"] = ended if sent == "whole" else JOB
    url, script = serve({
        "GET /v1/events?with_jobs=true": [Answer(events=[(1, "ended", data)])],
        # The look at the awaited job as the feed opens, then the read after the event.
        "GET /v1/jobs/j1": [Answer(body=JOB), Answer(body=ended)]})
    done = run(kind, url, lambda c: c.as_completed(["j1"], timeout=10))
    assert [(j.id, j.status) for j in done] == [("j1", "succeeded")]
    assert len(script.times("GET /v1/jobs/j1")) == (1 if sent == "whole" else 2)


@pytest.mark.parametrize("kind", KINDS)
def test_as_completed_reads_whole_what_a_listing_leaves_out_or_does_not_filter(serve, kind):
    """A service that ignores ``?id=`` lists the caller's newest jobs instead: the jobs
    it leaves out were taken for gone (a 404 for jobs that were running)."""
    ended = {**JOB, "status": "succeeded", "result": None}
    url, script = serve({
        "GET /v1/events?with_jobs=true": [Answer(events=[])],
        "GET /v1/jobs?id=j1&id=j2": [Answer(body={"jobs": [{**JOB, "id": "j9"}],
                                                   "next_before": None})],
        "GET /v1/jobs/j1": [Answer(body=ended)],
        "GET /v1/jobs/j2": [Answer(body={**ended, "id": "j2"})]})
    done = run(kind, url, lambda c: c.as_completed(["j1", "j2"], timeout=10))
    assert sorted(j.id for j in done) == ["j1", "j2"]
    assert len(script.times("GET /v1/jobs?id=j1&id=j2")) == 1


@pytest.mark.parametrize("kind", KINDS)
def test_a_stalled_stream_is_re_armed_before_the_deadline(serve, kind):
    # The first connection gives two events and then goes silent: with a deadline, both
    # clients re-open it within DEADLINE_POLL_S, resuming after event 2.
    url, script = serve({"GET /v1/jobs/j1/events": [
        Answer(events=[(1, "progress"), (2, "progress")], stall=True),
        Answer(events=[(3, "result")])]})
    started = time.monotonic()
    events = run(kind, url, lambda c: c.stream("j1", timeout=20))
    assert [e.id for e in events] == [1, 2, 3] and events[-1].final
    assert time.monotonic() - started < 5  # not the 20 s deadline
    opened = [s for s in script.seen if s.path == "/v1/jobs/j1/events"]
    assert len(opened) == 2 and opened[1].headers.get("Last-Event-ID") == "2"


@pytest.mark.parametrize("kind", KINDS)
def test_a_stream_ending_early_is_resumed_until_its_reconnects_run_out(serve, kind):
    # Each connection that brings an event ends the row of failures: eight early ends
    # with an event each pass with reconnects=2; three early ends with none do not.
    url, _ = serve({"GET /v1/jobs/j1/events": [
        *(Answer(events=[(n, "progress")]) for n in range(1, 9)),
        Answer(events=[(9, "result")])]})
    events = run(kind, url, lambda c: c.stream("j1", reconnects=2))
    assert [e.id for e in events] == list(range(1, 10))
    url, script = serve({"GET /v1/jobs/j1/events": [Answer(events=[])]})
    with pytest.raises(StreamError, match="ended early"):
        run(kind, url, lambda c: c.stream("j1", reconnects=2))
    assert len(script.times("GET /v1/jobs/j1/events")) == 3
