"""The real Redis at 127.0.0.1:6379 for tests: a key prefix per test, deleted afterwards."""

from __future__ import annotations

import uuid

import pytest

REDIS_URL = "redis://127.0.0.1:6379/0"


def redis_or_skip():
    """A sync client of the test Redis, or a skip saying why there is none."""
    try:
        import redis
    except ImportError:
        pytest.skip("the redis extra is not installed (pip install '.[redis]')")
    client = redis.Redis.from_url(REDIS_URL, socket_timeout=2, socket_connect_timeout=2)
    try:
        client.ping()
    except redis.RedisError as exc:
        pytest.skip(f"no Redis reachable at {REDIS_URL}: {exc}")
    return client


def fresh_prefix() -> str:
    return f"planner-test-{uuid.uuid4().hex}"


def delete_prefix(client, prefix: str) -> None:
    keys = list(client.scan_iter(match=f"{prefix}:*", count=1000))
    if keys:
        client.delete(*keys)
