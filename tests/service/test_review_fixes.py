"""Findings of the service code review, each a test that failed on the code before the fix."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from service.settings import ServiceSettings
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip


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

