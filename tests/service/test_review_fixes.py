"""Findings of the service code review, each a test that failed on the code before the fix."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import time

import pytest

import service.pool
from service.pool import WorkerPool
from service.settings import ServiceSettings
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip

pytestmark = pytest.mark.anyio


def test_a_password_in_the_redis_url_stays_out_of_the_settings_repr():
    settings = ServiceSettings(redis_url="redis://:s3cret-pw@127.0.0.1:6379/0")
    assert "s3cret-pw" not in repr(settings) and "s3cret-pw" not in str(settings)


def test_a_worker_node_logs_one_json_object_a_line_when_asked(tmp_path):
    sync = redis_or_skip()
    prefix = fresh_prefix()
    log = tmp_path / "node.log"
    env = {**os.environ, "PLANNER_REDIS_URL": REDIS_URL, "PLANNER_REDIS_PREFIX": prefix,
           "PLANNER_WORKERS": "1", "PLANNER_LOG_LEVEL": "info", "PLANNER_LOG_FORMAT": "json"}
    with log.open("w") as out:
        process = subprocess.Popen([sys.executable, "-m", "service.worker"], env=env,
                                   stdout=out, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        while "worker node" not in log.read_text():
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
    finally:
        process.terminate()
        process.wait(timeout=30)
        delete_prefix(sync, prefix)
        sync.close()
    lines = [line for line in log.read_text().splitlines() if "worker node" in line]
    record = json.loads(lines[0])
    assert record["logger"] == "service.worker" and record["level"] == "INFO"



def close_pipe_then_linger(conn, cancel, memory_limit_mb) -> None:
    """A worker whose pipe closes well before its process exits."""
    conn.close()
    time.sleep(3)


async def test_a_worker_is_reported_dead_once_its_process_has_exited(monkeypatch):
    """EOF on the pipe used to end the worker at once, joining it on the event loop for up
    to 1 s and then reporting a death whose process was still running."""
    monkeypatch.setattr(service.pool, "worker_main", close_pipe_then_linger)
    deaths: list[int | None] = []
    lags: list[float] = []
    pool = WorkerPool(1, lambda worker, message: None,
                      lambda worker: deaths.append(worker.process.exitcode))
    pool.start()
    loop = asyncio.get_running_loop()
    try:
        deadline = loop.time() + 30
        while not deaths and loop.time() < deadline:
            before = loop.time()
            await asyncio.sleep(0.01)
            lags.append(loop.time() - before)
    finally:
        await pool.close(0)
    assert deaths and deaths[0] is not None, deaths
    print(f"longest event-loop pause while the worker exited: {max(lags):.3f} s")
