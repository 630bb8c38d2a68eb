"""Shared mode: the Redis connections of the job store, the queue and the buckets, and its
outages as 503s."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from redis.asyncio import Redis
from redis.asyncio.retry import Retry
from redis.backoff import ConstantBackoff
from redis.exceptions import RedisError

from service.queue.redis_queue import RedisQueue
from service.settings import ServiceSettings
from service.store import StoreUnavailable
from service.store.redis_store import RedisJobStore


@contextlib.contextmanager
def unavailable() -> Iterator[None]:
    """A Redis failure becomes StoreUnavailable (a 503 the client may retry), never a 500
    or a hang."""
    try:
        yield
    except RedisError as exc:
        raise StoreUnavailable(f"the job store is unreachable ({type(exc).__name__}); "
                               "retry later") from exc


def redis_client(settings: ServiceSettings) -> Redis:
    t = settings.shared.redis_timeout_s
    return Redis.from_url(settings.redis_url, decode_responses=True, socket_timeout=t,
                          socket_connect_timeout=t, retry=Retry(ConstantBackoff(0.05), 1),
                          health_check_interval=10)


def connect(settings: ServiceSettings) -> tuple[RedisJobStore, RedisQueue]:
    redis = redis_client(settings)
    store = RedisJobStore(redis, settings, unavailable)
    return store, RedisQueue(redis, settings, unavailable, store)
