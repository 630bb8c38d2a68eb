"""Shutdown with event streams open: SIGTERM ends the jobs first, so each stream gets its
final ``error`` event (SHUTTING_DOWN), the client's feed its ``ended`` events and its end,
and the process exits within its grace, quietly."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import httpx

from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.servers import free_port

GRACE_S = 8.0
LONG = {"map": field_map(CASE1_OBSTACLES),
        "settings": {**LONG_JOB, "seed": 1}}


def start_logged_server(log_path: str) -> tuple[subprocess.Popen, str, threading.Thread]:
    """A real service process on loopback whose stderr (its log) a thread copies to
    ``log_path``. Through a pipe, not a file: the copy ends only once every process
    holding it has exited, multiprocessing's resource tracker included, which writes its
    warnings after the service itself has gone."""
    port = free_port()
    env = {**os.environ, "PLANNER_HOST": "127.0.0.1", "PLANNER_PORT": str(port),
           "PLANNER_WORKERS": "1", "PLANNER_LOG_LEVEL": "info",
           "PLANNER_SHUTDOWN_GRACE_S": str(GRACE_S)}
    process = subprocess.Popen([sys.executable, "-m", "service"], env=env,
                               stderr=subprocess.PIPE)
    copier = threading.Thread(target=copy_to, args=(process.stderr, log_path), daemon=True)
    copier.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                return process, url, copier
        except httpx.TransportError:
            pass
        assert process.poll() is None, f"server exited with {process.returncode}"
        time.sleep(0.1)
    process.kill()
    raise TimeoutError("server never became ready")


def copy_to(pipe, path: str) -> None:
    with open(path, "wb") as log:
        shutil.copyfileobj(pipe, log)


def test_sigterm_sends_open_streams_their_final_event_and_exits_in_time(tmp_path):
    log_path = str(tmp_path / "service.log")
    process, url, copier = start_logged_server(log_path)
    try:
        feed = httpx.stream("GET", f"{url}/v1/events", timeout=30)  # the client's feed
        feed_lines = feed.__enter__().iter_lines()
        jobs = [httpx.post(f"{url}/v1/jobs", json=LONG, timeout=10).json()["id"]
                for _ in range(2)]  # one running, one queued
        streams = [httpx.stream("GET", f"{url}/v1/jobs/{j}/events", timeout=30) for j in jobs]
        events: list[list[tuple[str, dict]]] = [[] for _ in jobs]
        lines = []
        for stream in streams:
            response = stream.__enter__()
            assert response.status_code == 200
            lines.append(response.iter_lines())
        # The running job's stream has begun (a progress event) before the signal.
        while not events[0]:
            read_event(lines[0], events[0])
        signalled = time.monotonic()
        process.send_signal(signal.SIGTERM)
        for it, got in zip(lines, events, strict=True):
            while not got or got[-1][0] not in ("result", "error"):
                read_event(it, got)
        ended: list[tuple[str, dict]] = []
        while len(ended) < 2:
            read_event(feed_lines, ended)
        assert list(feed_lines) == []  # and then the feed ends too
        streams_ended = time.monotonic() - signalled
        feed.__exit__(None, None, None)
        process.wait(timeout=GRACE_S + 5)
        exited = time.monotonic() - signalled
        for stream in streams:
            stream.__exit__(None, None, None)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert sorted(data["id"] for _, data in ended) == sorted(jobs)
    assert all(kind == "ended" and data["error_code"] == "SHUTTING_DOWN" for kind, data in ended)
    for got in events:
        kind, data = got[-1]
        assert kind == "error" and data["code"] == "SHUTTING_DOWN", got[-1]
    assert streams_ended < GRACE_S and exited < GRACE_S, (streams_ended, exited)
    # uvicorn raises the signal it caught again once it has shut down cleanly.
    assert process.returncode in (0, -signal.SIGTERM)
    copier.join(timeout=10)
    assert not copier.is_alive(), "a process still holds the service's stderr"
    with open(log_path, encoding="utf-8", errors="replace") as f:
        log = f.read()
    assert "Shutting down" in log  # the log was written at all
    assert "Traceback" not in log and " ERROR " not in log and "ERROR:" not in log, log
    # Nor a warning (the resource tracker's of leaked semaphores, once each worker's cancel
    # flag was a multiprocessing Event, which the re-raised signal's exit never released).
    assert "Warning" not in log, log


def read_event(lines, got: list[tuple[str, dict]]) -> None:
    """Read one SSE event (``event:`` then ``data:`` lines, a blank line) into ``got``."""
    kind, data = "", ""
    for line in lines:
        if line.startswith("event:"):
            kind = line.split(":", 1)[1].strip()
        elif line.startswith("data:"):
            data = line.split(":", 1)[1].strip()
        elif not line and kind:
            got.append((kind, json.loads(data)))
            return
    raise AssertionError(f"the stream ended without a final event after {got[-1:]}")
