"""The client at the edges: deadlines while no event comes, capped Retry-After waits, API
keys, and one-line CLI errors when the service cannot be reached."""

from __future__ import annotations

import asyncio
import http.server
import json
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from planner_client import AsyncPlannerClient, PlannerClient, PlannerError

from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.servers import free_port, start_server, stop_server

LONG = {**LONG_JOB, "nodes": 5, "seed": 2}
KEY = "fleet-key-0123456789abcdef"
EXAMPLE = Path(__file__).resolve().parents[2] / "clients" / "python" / "examples" / "warehouse.json"


@pytest.fixture
def busy(live) -> Iterator[tuple[str, list[str]]]:
    """The live server with both workers on long jobs, and a third job queued behind them
    (a queued job sends no events)."""
    with PlannerClient(live.url) as client:
        ids = [client.submit(field_map(CASE1_OBSTACLES), settings=LONG).id for _ in range(3)]
        yield live.url, ids
        for job_id in ids:
            client.cancel(job_id)


def test_wait_raises_near_its_timeout_while_no_event_comes(busy):
    url, (running, _, queued) = busy
    with PlannerClient(url) as client:
        for job_id in (queued, running):
            started = time.monotonic()
            with pytest.raises(TimeoutError):
                client.wait(job_id, timeout=1)
            assert time.monotonic() - started < 2.0  # it was 6.1 s
        started = time.monotonic()
        with pytest.raises(TimeoutError):
            for _ in client.stream(queued, timeout=3):
                pass
        assert 2.9 < time.monotonic() - started < 4.5  # idle reads re-armed, not given up


def test_async_wait_raises_near_its_timeout(busy):
    url, (_, _, queued) = busy

    async def scenario() -> float:
        async with AsyncPlannerClient(url) as client:
            started = time.monotonic()
            with pytest.raises(TimeoutError):
                await client.wait(queued, timeout=1)
            return time.monotonic() - started

    assert asyncio.run(scenario()) < 2.0


def test_async_stream_takes_a_timeout_as_the_sync_one_does(busy):
    url, (running, _, queued) = busy

    async def scenario(job_id: str) -> tuple[float, int]:
        async with AsyncPlannerClient(url) as client:
            started, seen = time.monotonic(), 0
            with pytest.raises(TimeoutError):
                async for _ in client.stream(job_id, timeout=1.5):
                    seen += 1
            return time.monotonic() - started, seen

    for job_id in (queued, running):
        took, _ = asyncio.run(scenario(job_id))
        assert 1.4 < took < 2.5


class Always429(http.server.BaseHTTPRequestHandler):
    def do_POST(self) -> None:  # noqa: N802 (http.server's naming)
        body = json.dumps({"type": "about:blank", "title": "Queue full", "status": 429,
                           "detail": "full", "code": "QUEUE_FULL"}).encode()
        self.send_response(429)
        self.send_header("Retry-After", "3600")
        self.send_header("Content-Type", "application/problem+json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture
def always_429() -> Iterator[str]:
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Always429)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


def test_a_long_retry_after_is_capped(always_429):
    with PlannerClient(always_429, retries=2, max_retry_wait=0.2) as client:
        started = time.monotonic()
        with pytest.raises(PlannerError) as err:
            client.submit(field_map(CASE1_OBSTACLES))
    assert err.value.code == "QUEUE_FULL"
    assert 0.4 <= time.monotonic() - started < 3  # two waits of 0.2 s, not of an hour

    async def scenario() -> None:
        async with AsyncPlannerClient(always_429, retries=1, max_retry_wait=0.1) as client:
            await client.submit(field_map(CASE1_OBSTACLES))

    started = time.monotonic()
    with pytest.raises(PlannerError):
        asyncio.run(scenario())
    assert time.monotonic() - started < 3


@pytest.fixture(scope="module")
def keyed():
    server = start_server(PLANNER_WORKERS="1", PLANNER_ACCESS__API_KEYS=f"robots:{KEY}")
    yield server
    stop_server(server)


def test_the_api_key_comes_from_the_argument_or_the_environment(keyed, monkeypatch):
    monkeypatch.delenv("PLANNER_API_KEY", raising=False)
    with PlannerClient(keyed.url) as client, pytest.raises(PlannerError) as err:
        client.algorithms()
    assert err.value.status == 401 and err.value.code == "UNAUTHORIZED"
    with PlannerClient(keyed.url, api_key=KEY) as client:
        assert "gwo-woa" in client.algorithms()["algorithms"]
    monkeypatch.setenv("PLANNER_API_KEY", KEY)
    with PlannerClient(keyed.url) as client:
        assert "gwo-woa" in client.algorithms()["algorithms"]

    async def scenario() -> dict:
        async with AsyncPlannerClient(keyed.url) as client:
            return await client.algorithms()

    assert "gwo-woa" in asyncio.run(scenario())["algorithms"]


def cli(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "planner_client", *args], capture_output=True,
                          text=True, timeout=120, env=env)


def test_the_cli_takes_the_api_key(keyed, tmp_path):
    import os

    env = {k: v for k, v in os.environ.items() if k != "PLANNER_API_KEY"}
    out = tmp_path / "r.json"
    run = cli("plan", str(EXAMPLE), "--url", keyed.url, "--out", str(out), env=env)
    assert run.returncode == 1 and "401 UNAUTHORIZED" in run.stderr
    run = cli("plan", str(EXAMPLE), "--url", keyed.url, "--api-key", KEY, "--out", str(out),
              env=env)
    assert run.returncode == 0, run.stderr
    run = cli("plan", str(EXAMPLE), "--url", keyed.url, "--out", str(out),
              env={**env, "PLANNER_API_KEY": KEY})
    assert run.returncode == 0, run.stderr


def test_the_cli_says_in_one_line_that_nothing_listens():
    url = f"http://127.0.0.1:{free_port()}"
    run = cli("plan", str(EXAMPLE), "--url", url)
    assert run.returncode == 1
    assert run.stderr.startswith(f"error: cannot connect to {url}")
    assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1


def test_the_cli_says_in_one_line_that_the_service_did_not_answer():
    with socket.create_server(("127.0.0.1", 0)) as silent:  # accepts, never answers
        url = f"http://127.0.0.1:{silent.getsockname()[1]}"
        run = cli("plan", str(EXAMPLE), "--url", url, "--timeout", "0.5")
    assert run.returncode == 1
    assert run.stderr.startswith(f"error: {url} did not answer in time")
    assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1
