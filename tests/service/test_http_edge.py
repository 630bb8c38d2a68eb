"""The HTTP edge under hostile input, each answer bounded in time and memory: in-process
over ASGI where the app decides, a real uvicorn where the server does (timeouts,
connection caps, logs, the event loop's latency)."""

from __future__ import annotations

import json
import logging
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path

import httpx
import pytest

from service.app import create_app
from service.logs import EveryFewSeconds, json_formatter
from service.problems import ServiceError
from service.settings import ServiceSettings
from tests.maps import field_map
from tests.servers import free_port, start_server, stop_server, wait_until_ready
from tests.service.conftest import API_KEYS, problem_of, wait_ready

JSON = {"content-type": "application/json"}


def plan_body(**settings) -> dict:
    return {"map": field_map([(50, 50, 10)]),
            "settings": {"population": 10, "iterations": 10, "nodes": 4, "seed": 1, **settings}}


def bad_obstacles(n: int, obstacle: str = '{"x":1}') -> bytes:
    """A plan body whose ``n`` obstacles each miss fields: ~8 bytes and 2 errors apiece."""
    head = json.dumps(plan_body())[:-1].replace('"obstacles": [{"x": 50, "y": 50, "r": 10}]',
                                                '"obstacles": []')
    return head.replace('"obstacles": []', '"obstacles": [' + ",".join([obstacle] * n) + "]"
                        ).encode() + b"}"


async def _app_client(settings: ServiceSettings, **routes) -> AsyncIterator[httpx.AsyncClient]:
    app = create_app(settings)
    for path, endpoint in routes.items():
        app.add_api_route(f"/{path}", endpoint)
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app, raise_app_exceptions=False)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            await wait_ready(c)
            yield c


async def leaks_worker_text() -> None:
    raise ServiceError(500, "INTERNAL", "planner failed: ValueError('/secret/path 42')")


async def crashes() -> None:
    raise RuntimeError("/secret/path 42")


@pytest.fixture(scope="module")
async def edge(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    settings = ServiceSettings(workers=1, access={"rate_limit_per_s": 0},
                               limits={"max_obstacles": 10_000})
    async for c in _app_client(settings, leak=leaks_worker_text, crash=crashes):
        yield c


pytestmark = pytest.mark.anyio


async def test_a_chunked_body_over_the_limit_is_413(edge):
    over = ServiceSettings().limits.max_body_bytes + 100_000

    async def chunks():
        for _ in range(over // 100_000):
            yield b" " * 100_000  # past the default limit in all, no Content-Length

    problem_of(await edge.post("/v1/plan", content=chunks(), headers=JSON), 413,
               "PAYLOAD_TOO_LARGE")
    declared = {**JSON, "content-length": str(over)}
    problem_of(await edge.post("/v1/plan", content=b"{}", headers=declared), 413,
               "PAYLOAD_TOO_LARGE")


@pytest.mark.parametrize(("body", "detail"), [
    (b"[" * 100_000 + b"]" * 100_000, "nested too deeply"),
    (b'{"map": {"bounds": "\xff\xfe"}}', "not UTF-8"),
    (b'{"map": {}, "map": {}}', "duplicate key 'map'"),
    (json.dumps(plan_body()).replace('"seed": 1', '"seed": 1, "seed": 2').encode(),
     "duplicate key 'seed'"),
    (b"", "Expecting value"),
], ids=["deep nesting", "invalid utf-8", "duplicate top key", "duplicate inner key", "empty"])
async def test_bodies_that_are_not_strict_json_are_400_invalid_json(edge, body, detail):
    assert detail in problem_of(await edge.post("/v1/plan", content=body, headers=JSON), 400,
                                "INVALID_JSON")["detail"]


async def test_an_integer_too_long_to_read_is_400_invalid_json_on_any_route(edge, caplog):
    """Past Python's int-string limit json.loads raises a plain ValueError: it was a 500
    with two tracebacks in the log, on every route a body reaches."""
    huge = b'{"map": ' + b"1" * 4_301 + b"}"
    for path in ("/v1/jobs", "/v1/plan"):
        problem = problem_of(await edge.post(path, content=huge, headers=JSON), 400,
                             "INVALID_JSON")
        assert "more than 4,300 digits" in problem["detail"]
    # A path no route has is 404 before its body is read.
    problem_of(await edge.post("/no/such/route", content=huge, headers=JSON), 404, "NOT_FOUND")
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR]


@pytest.mark.parametrize("content_type", ["text/plain", "application/evil+json",
                                          "application/x-www-form-urlencoded", None])
async def test_only_application_json_is_accepted(edge, content_type):
    headers = {} if content_type is None else {"content-type": content_type}
    r = await edge.post("/v1/jobs", content=json.dumps(plan_body()), headers=headers)
    problem_of(r, 415, "UNSUPPORTED_MEDIA_TYPE")
    assert (await edge.get("/v1/jobs")).json()["jobs"] == []  # nothing was queued


async def test_json_with_a_charset_parameter_is_json(edge):
    r = await edge.post("/v1/plan", content=json.dumps(plan_body()),
                        headers={"content-type": "Application/JSON; charset=utf-8"})
    assert r.status_code == 200, r.text


async def test_300000_invalid_obstacles_get_a_small_answer_at_once(edge):
    body = bad_obstacles(300_000)
    assert 2_000_000 < len(body) < 4_000_000
    started = time.perf_counter()
    r = await edge.post("/v1/plan", content=body, headers=JSON)
    took = time.perf_counter() - started
    problem = problem_of(r, 422, "LIMIT_EXCEEDED")
    assert problem["errors"][0]["loc"] == ["body", "map", "obstacles"]
    assert len(r.content) < 2_000 and took < 10  # it was 110 MB and 32 s


async def test_validation_errors_are_capped_at_20_with_a_bounded_detail(edge):
    r = await edge.post("/v1/plan", content=bad_obstacles(10_000, "{}"), headers=JSON)
    problem = problem_of(r, 422, "INVALID_REQUEST")
    assert len(problem["errors"]) == 20
    assert "29,980 more errors" in problem["detail"]
    assert len(r.content) < 10_000
    long_loc = {"map": field_map(), "settings": {"x" * 100_000: 1}}
    problem = problem_of(await edge.post("/v1/plan", json=long_loc), 422, "INVALID_REQUEST")
    assert len(json.dumps(problem)) < 2_000


@pytest.mark.parametrize("body", [{"map": None}, {"map": [1]}, {"map": {"obstacles": 3}}, 7,
                                  None, "map"])
async def test_bodies_of_any_shape_get_a_422(edge, body):
    problem_of(await edge.post("/v1/plan", content=json.dumps(body), headers=JSON), 422,
               "INVALID_REQUEST")


async def test_more_keys_than_a_plan_within_the_limits_has_are_refused(edge):
    many = {"map": field_map(), "settings": {f"k{i}": 0 for i in range(40_000)}}
    problem_of(await edge.post("/v1/plan", json=many), 422, "LIMIT_EXCEEDED")


async def test_request_headers_over_the_limit_are_431_in_any_shape(edge):
    """The protocol's cap counts only a head still arriving: one that comes in one read
    gets through it at any size, as one 70,000-byte header or 5,000 small ones."""
    for headers in ({"x-big": "a" * 70_000}, [(f"x-h{i}", "v") for i in range(5_000)]):
        r = await edge.get("/healthz", headers=headers)
        problem = problem_of(r, 431, "HEADERS_TOO_LARGE")
        assert "16,384 bytes" in problem["detail"] and r.headers["connection"] == "close"
    assert (await edge.get("/healthz", headers={"x-big": "a" * 15_000})).status_code == 200


async def test_the_header_limit_counts_the_request_line(edge):
    """A 20,000-byte query string is as much of the request head as a 20,000-byte header."""
    r = await edge.get("/v1/jobs", params={"q": "a" * 20_000})
    problem = problem_of(r, 431, "HEADERS_TOO_LARGE")
    assert "request line and headers" in problem["detail"]
    r = await edge.get("/healthz/" + "a" * 20_000)
    problem_of(r, 431, "HEADERS_TOO_LARGE")
    assert (await edge.get("/v1/jobs", params={"q": "a" * 10_000})).status_code == 200


async def test_internal_errors_do_not_show_their_text(edge):
    for path in ("/leak", "/crash"):
        r = await edge.get(path)
        problem = problem_of(r, 500, "INTERNAL")
        assert "secret" not in r.text and problem["detail"] == "unexpected server error"


async def test_metrics_do_not_take_a_raw_method_as_a_label(edge):
    for i in range(20):
        await edge.request("X" * 1_000 + str(i), "/healthz")
    text = (await edge.get("/metrics")).text
    assert "XXXX" not in text
    assert 'method="other"' in text and len(text) < 50_000


async def test_cors_is_off_by_default(edge):
    r = await edge.get("/healthz", headers={"Origin": "https://evil.example"})
    assert "access-control-allow-origin" not in r.headers
    r = await edge.options("/v1/plan", headers={"Origin": "https://evil.example",
                                                "Access-Control-Request-Method": "POST"})
    assert "access-control-allow-origin" not in r.headers


async def test_cors_answers_the_allowed_origins_only(anyio_backend):
    settings = ServiceSettings(workers=1, access={"cors_origins": "https://fleet.example",
                                                  "trusted_hosts": "planner, *.fleet.example"})
    async for c in _app_client(settings):
        ok = await c.options("/v1/plan", headers={"Origin": "https://fleet.example",
                                                  "Access-Control-Request-Method": "POST"})
        assert ok.headers["access-control-allow-origin"] == "https://fleet.example"
        no = await c.get("/healthz", headers={"Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in no.headers
        problem_of(await c.get("/healthz", headers={"Host": "evil.example"}), 400,
                   "INVALID_HOST")
        for host in ("a.fleet.example:8000", "PLANNER", "planner:8000"):
            assert (await c.get("/healthz", headers={"Host": host})).status_code == 200
        for host in ("fleet.example", "[::1]:8000", "planner.evil.example"):
            problem_of(await c.get("/healthz", headers={"Host": host}), 400, "INVALID_HOST")


async def test_rate_limit_answers_429_with_retry_after_per_client(anyio_backend):
    settings = ServiceSettings(workers=1, access={"rate_limit_per_s": 0.5, "rate_limit_burst": 3,
                                                  "read_rate_limit_per_s": 2,
                                                  "read_rate_limit_burst": 2})
    async for c in _app_client(settings):
        first = await c.get("/v1/algorithms")
        assert first.headers["ratelimit-policy"] == '"read";q=2;w=1'
        assert first.headers["ratelimit"] == '"read";r=1;t=1'
        assert (await c.get("/v1/algorithms")).status_code == 200
        r = await c.get("/v1/algorithms")
        problem_of(r, 429, "RATE_LIMITED")
        assert r.headers["retry-after"] == "1" and r.headers["ratelimit"].startswith('"read";r=0;')
        assert (await c.get("/healthz")).status_code == 200  # probes are never limited
        # Submissions have a bucket of their own, untouched by the reads.
        codes = [(await c.delete("/v1/jobs/" + "0" * 32)).status_code for _ in range(3)]
        assert codes == [404, 404, 404]
        r = await c.delete("/v1/jobs/" + "0" * 32)
        problem_of(r, 429, "RATE_LIMITED")
        assert 1 <= int(r.headers["retry-after"]) <= 2
        # A token every 2 s, the last taken just now: the problem says when, to the ms.
        assert 1.5 < r.json()["retry_after"] <= 2.0
        assert r.headers["ratelimit-policy"] == '"submit";q=3;w=6'


async def test_docs_work_offline(edge):
    page = (await edge.get("/docs")).text
    assert "/docs/assets/swagger-ui-bundle.js" in page
    assert "https://" not in page and "http://" not in page
    js = await edge.get("/docs/assets/swagger-ui-bundle.js")
    assert js.status_code == 200 and len(js.content) > 100_000
    assert (await edge.get("/docs/assets/swagger-ui.css")).status_code == 200


async def test_openapi_has_problem_schemas_and_the_service_limits(anyio_backend):
    settings = ServiceSettings(workers=1, limits={"max_population": 300, "max_iterations": 700,
                                                  "max_nodes": 9, "max_obstacles": 123})
    async for c in _app_client(settings):
        spec = (await c.get("/openapi.json")).json()
    for path, operations in spec["paths"].items():
        for name, operation in operations.items():
            for status, response in operation["responses"].items():
                if status[0] in "45":
                    content = response["content"]["application/problem+json"]
                    assert content["schema"], (path, name, status)
    assert spec["components"]["schemas"]["ProblemDetails"]["properties"]["code"]
    props = spec["components"]["schemas"]["AlgorithmSettings"]["properties"]
    assert props["population"]["maximum"] == 300 and props["iterations"]["maximum"] == 700
    assert props["nodes"]["anyOf"][0]["maximum"] == 9
    assert spec["components"]["schemas"]["MapModel"]["properties"]["obstacles"]["maxItems"] == 123
    assert "415" in spec["paths"]["/v1/plan"]["post"]["responses"]
    assert "431" in spec["paths"]["/healthz"]["get"]["responses"]  # every path


def test_accept_failures_are_logged_once_in_a_while_without_tracebacks():
    quiet = EveryFewSeconds("socket.accept() out of system", interval_s=60)
    logger = logging.getLogger("test.accept")
    records = []
    for _ in range(1_000):
        record = logger.makeRecord("asyncio", logging.ERROR, __file__, 1,
                                   "socket.accept() out of system resource\nsocket: <...>",
                                   None, (OSError, OSError(24, "Too many open files"), None))
        if quiet.filter(record):
            records.append(record)
    assert len(records) == 1 and records[0].exc_info is None
    other = logger.makeRecord("asyncio", logging.ERROR, __file__, 1, "other", None, None)
    assert quiet.filter(other)


def test_json_log_lines_carry_their_extras():
    record = logging.getLogger("service.jobs").makeRecord(
        "service.jobs", logging.INFO, __file__, 1, "job %s done", ("abc",), None,
        extra={"job_id": "abc", "client": "alice"})
    line = json.loads(json_formatter().format(record))
    assert line["message"] == "job abc done" and line["job_id"] == "abc"
    assert line["client"] == "alice" and line["level"] == "INFO"
    assert line["logger"] == "service.jobs"
    assert datetime.fromisoformat(line["time"]).utcoffset() == timedelta(0)
    try:
        raise ValueError("boom")
    except ValueError:
        failed = logging.getLogger("service").makeRecord(
            "service", logging.ERROR, __file__, 1, "failed", None, sys.exc_info())
    assert "ValueError: boom" in json.loads(json_formatter().format(failed))["exception"]


# --- a real uvicorn: what only the server process decides ---------------------------------


@dataclass
class Served:
    url: str
    port: int
    log: Path
    pid: int

    def peak_rss_mb(self) -> float:
        """The service process's peak resident memory so far (VmHWM)."""
        with open(f"/proc/{self.pid}/status") as f:
            line = next(x for x in f if x.startswith("VmHWM:"))
        return int(line.split()[1]) / 1024


@pytest.fixture(scope="module")
def served(tmp_path_factory) -> Iterator[Served]:
    port = free_port()
    log = tmp_path_factory.mktemp("edge") / "service.log"
    env = {**os.environ, "PLANNER_HOST": "127.0.0.1", "PLANNER_PORT": str(port),
           "PLANNER_WORKERS": "1", "PLANNER_LOG_LEVEL": "info", "PLANNER_LOG_FORMAT": "json",
           "PLANNER_HTTP__HEADER_TIMEOUT_S": "1", "PLANNER_HTTP__BODY_TIMEOUT_S": "1",
           "PLANNER_HTTP__KEEP_ALIVE_S": "1", "PLANNER_HTTP__LIMIT_CONCURRENCY": "30",
           "PLANNER_ACCESS__RATE_LIMIT_PER_S": "0"}
    with log.open("w") as out:
        process = subprocess.Popen([sys.executable, "-m", "service"], env=env, stdout=out,
                                   stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        wait_until_ready(url, process)
        yield Served(url, port, log, process.pid)
    finally:
        process.terminate()
        process.wait(timeout=30)


def closed_within(sock: socket.socket, seconds: float) -> float | None:
    """Seconds until the server closed ``sock`` (reading what it sent), or None."""
    started = time.monotonic()
    sock.settimeout(0.2)
    while time.monotonic() - started < seconds:
        try:
            if sock.recv(65536) == b"":
                return time.monotonic() - started
        except TimeoutError:
            continue
        except ConnectionResetError:
            return time.monotonic() - started
    return None


def test_an_idle_connection_is_closed_after_the_head_timeout(served):
    with socket.create_connection(("127.0.0.1", served.port)) as sock:
        took = closed_within(sock, 5)
    assert took is not None and took < 3


def test_a_trickled_request_head_is_closed_after_the_head_timeout(served):
    with socket.create_connection(("127.0.0.1", served.port)) as sock:
        started = time.monotonic()
        closed = False
        for byte in b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: " + b"a" * 100:
            try:
                sock.sendall(bytes([byte]))
            except (BrokenPipeError, ConnectionResetError):
                closed = True
                break
            time.sleep(0.1)
            if time.monotonic() - started > 5:
                break
        closed = closed or closed_within(sock, 1) is not None
    assert closed and time.monotonic() - started < 5


def test_an_answer_before_the_body_lets_the_client_finish_sending_it(tmp_path):
    """A 401 goes out before the body is read; a client (httpx among them) sends its whole
    body before it reads the answer, so the connection must not be closed as a head that
    never came while the body is still arriving, slower than the head timeout."""
    server = start_server(PLANNER_ACCESS__API_KEYS=API_KEYS, PLANNER_HTTP__HEADER_TIMEOUT_S="1",
                          PLANNER_HTTP__BODY_TIMEOUT_S="30", PLANNER_WORKERS="1")
    body = json.dumps({"map": field_map(), "pad": "x" * 30_000}).encode()
    try:
        with socket.create_connection(("127.0.0.1", int(server.url.rsplit(":", 1)[1]))) as sock:
            sock.sendall(b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json"
                         b"\r\nAuthorization: Bearer " + b"w" * 32 + b"\r\nContent-Length: "
                         + str(len(body)).encode() + b"\r\n\r\n")
            for start in range(0, len(body), 2_500):  # over about 3 s
                sock.sendall(body[start:start + 2_500])
                time.sleep(0.25)
            sock.settimeout(5)
            answer = sock.recv(65536)
            assert answer.startswith(b"HTTP/1.1 401"), answer[:200]
            # Still open for the next request.
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n")
            assert sock.recv(65536).startswith(b"HTTP/1.1 200")
    finally:
        stop_server(server)


def test_a_body_sent_too_slowly_is_408(served):
    with socket.create_connection(("127.0.0.1", served.port)) as sock:
        sock.sendall(b"POST /v1/plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                     b"Content-Length: 1000\r\n\r\n{\"map\": ")
        sock.settimeout(5)
        started = time.monotonic()
        answer = b""
        while chunk := sock.recv(65536):  # the server closes the connection after it
            answer += chunk
    assert answer.startswith(b"HTTP/1.1 408") and b"REQUEST_TIMEOUT" in answer
    assert time.monotonic() - started < 4


def test_an_oversized_request_head_is_refused_before_it_ends(served):
    with socket.create_connection(("127.0.0.1", served.port)) as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 40_000)
        sock.settimeout(5)
        answer = sock.recv(65536)
    assert answer.startswith(b"HTTP/1.1 400")


def test_a_request_head_over_the_limit_in_one_write_is_431(served):
    with socket.create_connection(("127.0.0.1", served.port)) as sock:
        sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 20_000 + b"\r\n\r\n")
        sock.settimeout(5)
        answer = b""
        while chunk := sock.recv(65536):  # the server closes the connection after it
            answer += chunk
    assert answer.startswith(b"HTTP/1.1 431") and b"HEADERS_TOO_LARGE" in answer, answer[:300]


def test_connections_past_the_cap_get_503(served):
    # The idle connections that fill the cap are closed by the 1 s head timeout: a stall of
    # the machine between opening them and asking can empty the cap, so a round is tried
    # afresh, up to three times; a cap that is not enforced answers 200 in every one.
    codes = []
    for _ in range(3):
        socks = [socket.create_connection(("127.0.0.1", served.port)) for _ in range(30)]
        try:
            time.sleep(0.2)
            codes.append(httpx.get(f"{served.url}/healthz", timeout=5).status_code)
        finally:
            for s in socks:
                s.close()
        if codes[-1] == 503:
            break
    assert codes[-1] == 503, codes
    time.sleep(0.3)
    assert httpx.get(f"{served.url}/healthz", timeout=5).status_code == 200


def healthz_during(url: str, send: callable) -> tuple[httpx.Response, list[float]]:
    """``send()``'s answer, and /healthz latencies measured while it ran."""
    answer: list[httpx.Response] = []
    worker = threading.Thread(target=lambda: answer.append(send()))
    latencies = []
    with httpx.Client(timeout=30) as probe:
        worker.start()
        while worker.is_alive():
            started = time.perf_counter()
            assert probe.get(f"{url}/healthz").status_code == 200
            latencies.append(time.perf_counter() - started)
            time.sleep(0.01)
    worker.join()
    return answer[0], latencies


@pytest.mark.parametrize("body", [bad_obstacles(300_000), bad_obstacles(10_000, '{"a":0,"b":0}')],
                         ids=["300000 bad obstacles", "10000 obstacles of bad keys"])
def test_the_event_loop_answers_healthz_during_the_worst_bodies(served, body):
    before = served.peak_rss_mb()
    r, latencies = healthz_during(served.url, lambda: httpx.post(
        f"{served.url}/v1/plan", content=body, headers=JSON, timeout=60))
    assert r.status_code == 422 and len(r.content) < 10_000
    print(f"\n{len(body):,} bytes: answered {r.status_code} with {len(r.content):,} bytes; "
          f"/healthz max {max(latencies) * 1000:.0f} ms over {len(latencies)} probes; "
          f"service peak RSS {before:.0f} -> {served.peak_rss_mb():.0f} MB")
    assert served.peak_rss_mb() - before < 500  # it was 7 GB near the body limit
    assert max(latencies) < 5.0  # it was 28 s; figures are printed, not asserted tightly


def test_json_logs_have_one_object_a_line_with_the_request(served):
    httpx.get(f"{served.url}/v1/jobs/nope")
    time.sleep(0.2)
    lines = [json.loads(line) for line in served.log.read_text().splitlines() if line.strip()]
    request = [x for x in lines if x.get("route") == "/v1/jobs/{job_id}"]
    assert request and request[-1]["status"] == 404 and request[-1]["client"] == "anonymous"
    assert request[-1]["method"] == "GET" and request[-1]["duration_ms"] >= 0


def test_accept_failures_under_fd_exhaustion_do_not_flood_the_log(tmp_path):
    import resource

    port, log = free_port(), tmp_path / "service.log"
    env = {**os.environ, "PLANNER_HOST": "127.0.0.1", "PLANNER_PORT": str(port),
           "PLANNER_WORKERS": "1", "PLANNER_LOG_LEVEL": "info",
           "PLANNER_ACCESS__RATE_LIMIT_PER_S": "0"}
    with log.open("w") as out:
        process = subprocess.Popen([sys.executable, "-m", "service"], env=env, stdout=out,
                                   stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    socks: list[socket.socket] = []
    try:
        wait_until_ready(url, process)
        _, hard = resource.prlimit(process.pid, resource.RLIMIT_NOFILE)
        open_fds = len(os.listdir(f"/proc/{process.pid}/fd"))
        resource.prlimit(process.pid, resource.RLIMIT_NOFILE, (open_fds + 2, hard))
        size = log.stat().st_size
        socks = [socket.create_connection(("127.0.0.1", port)) for _ in range(30)]
        time.sleep(4)
        # The fault really happened: every descriptor the process may have is in use.
        exhausted = len(os.listdir(f"/proc/{process.pid}/fd")) == open_fds + 2
        grown = log.stat().st_size - size
        text = log.read_text()
        for s in socks:
            s.close()
        socks = []
        resource.prlimit(process.pid, resource.RLIMIT_NOFILE, (hard, hard))
        time.sleep(1.5)  # asyncio retries accepting a second after a failure
        assert httpx.get(f"{url}/healthz", timeout=5).status_code == 200
    finally:
        for s in socks:
            s.close()
        process.terminate()
        process.wait(timeout=30)
    assert exhausted and "socket.accept() out of system resource" in text
    print(f"\naccept failures for 4 s wrote {grown:,} bytes of log")
    assert grown < 5_000, text[-2000:]  # it was 72 MB in 10 s
