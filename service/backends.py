"""Which job store, queue and token buckets a process uses: in memory (embedded) or Redis
(shared mode)."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from dataclasses import dataclass

from service.buckets import Buckets, LocalBuckets
from service.queue import JobQueue
from service.queue.memory import MemoryQueue
from service.settings import ServiceSettings
from service.store import JobStore
from service.store.memory import MemoryJobStore


@dataclass(frozen=True)
class Backends:
    store: JobStore
    queue: JobQueue
    shared: bool


def backends(settings: ServiceSettings) -> Backends:
    if settings.redis_url is None:
        store = MemoryJobStore(settings.jobs.job_ttl_s, settings.jobs.max_jobs_kept,
                               settings.events.max_event_log_bytes,
                               settings.events.max_event_logs_bytes,
                               settings.jobs.max_kept_jobs_bytes, settings.events.max_feed_events)
        return Backends(store, MemoryQueue(store), shared=False)
    from service.shared import connect  # needs the redis extra

    store, queue = connect(settings)
    return Backends(store, queue, shared=True)


# Clients (or addresses) whose rate-limit buckets a process keeps at once.
MAX_LIMITED_CLIENTS = 10_000


@dataclass(frozen=True)
class Limits:
    """The buckets of the rate limits and of the failed-key throttle, and how to close
    their connection."""

    rate: Buckets
    auth: Buckets
    aclose: Callable[[], Awaitable[None]]


def limits(settings: ServiceSettings) -> Limits:
    """This process's buckets, or in shared mode Redis's (deployment-wide), with this
    process's as the fallback while Redis is out."""
    if settings.redis_url is None:
        async def nothing() -> None:
            return None

        return Limits(LocalBuckets(MAX_LIMITED_CLIENTS),
                      LocalBuckets(settings.access.max_auth_sources), nothing)
    from service.redis_buckets import RedisBuckets
    from service.shared import redis_client

    # One client of Redis for both, so that an outage is found out once; its fallback
    # holds both kinds (their keys are apart by policy name).
    redis = redis_client(settings)
    shared = RedisBuckets(redis, f"{settings.shared.redis_prefix}:bucket",
                          LocalBuckets(MAX_LIMITED_CLIENTS + settings.access.max_auth_sources))
    return Limits(shared, shared, redis.aclose)
