"""Which job store and queue a process uses: in memory (embedded) or Redis (shared mode)."""

from __future__ import annotations

from dataclasses import dataclass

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
        store = MemoryJobStore(settings.job_ttl_s, settings.max_jobs_kept,
                               settings.max_event_log_bytes, settings.max_event_logs_bytes,
                               settings.max_kept_jobs_bytes, settings.max_feed_events)
        return Backends(store, MemoryQueue(), shared=False)
    from service.shared import connect  # needs the redis extra

    store, queue = connect(settings)
    return Backends(store, queue, shared=True)
