"""The Redis commands a job costs in shared mode, counted by Redis's MONITOR.

Runs ``bench_fleet``'s queued and naive ways (``--jobs`` small jobs from one client on a
2-worker shared-mode service, under a key prefix of its own) while a MONITOR connection
counts every command the service sends that names one of its keys, each Lua script by its
name (``queue.START``, ``store.END``, ``buckets.TAKE`` ...), the commands scripts run
inside Redis and the connections' handshakes (HELLO, PING) apart. Prints
each way's commands a job, most frequent first. In this shared mode each command is a
round trip whose socket write and reply cost the API process's CPU, on the cores its
workers use; MONITOR slows Redis down, so the run's pace here means nothing.

Run: python -m tests.bench.bench_round_trips [--jobs N] [--redis-url redis://...]
"""

from __future__ import annotations

import argparse
import asyncio
import hashlib
import threading
import time
import uuid
from collections import Counter

from redis import Redis

from service import redis_buckets
from service.queue import redis_queue
from service.store import redis_store
from tests.bench.bench_fleet import YARDSTICK, batch, naive
from tests.servers import start_server, stop_server


def script_names() -> dict[str, str]:
    """Each Lua script's SHA1 (what EVALSHA names) and the name it has in the code."""
    found = {}
    for module, short in ((redis_queue, "queue"), (redis_store, "store"),
                          (redis_buckets, "buckets")):
        for name, value in vars(module).items():
            if name.isupper() and isinstance(value, str) and "redis.call" in value:
                found[hashlib.sha1(value.encode()).hexdigest()] = f"{short}.{name}"
    return found


def count_commands(url: str, prefix: str, stop: threading.Event, counts: Counter) -> None:
    """Count the commands that name a key under ``prefix`` (every command of the service
    but its connections' own handshakes) until ``stop`` is set and one more command comes
    to end the MONITOR's wait; other programs on the same Redis are left out."""
    names = script_names()
    with Redis.from_url(url).monitor() as monitor:
        for command in monitor.listen():
            if stop.is_set():
                return
            words = command["command"].split()
            if command.get("client_type") == "lua" or prefix not in command["command"]:
                continue
            name = words[0].lower()
            if name == "evalsha":
                name = names.get(words[1].strip('"'), "a script of another program")
            counts[name] += 1


def measure(kind: str, jobs: int, url: str) -> tuple[Counter, Counter]:
    """``kind``'s statuses and the commands it cost, on a fresh shared-mode service."""
    prefix = f"bench-trips-{uuid.uuid4().hex[:8]}"
    env = {"PLANNER_WORKERS": "2", "PLANNER_REDIS_URL": url,
           "PLANNER_SHARED__REDIS_PREFIX": prefix, **(YARDSTICK if kind == "queued" else {})}
    server = start_server(**env)
    redis = Redis.from_url(url)
    counts: Counter = Counter()
    stop = threading.Event()
    try:
        batch(server.url, 20)  # warm: every worker has planned once
        counter = threading.Thread(target=count_commands, args=(url, prefix, stop, counts),
                                   daemon=True)
        counter.start()
        time.sleep(0.5)
        run = asyncio.run(naive(server.url, jobs)) if kind == "naive" else batch(server.url,
                                                                                  jobs)
        stop.set()
        redis.ping()
        counter.join(5)
    finally:
        stop_server(server)
        for key in redis.scan_iter(f"{prefix}:*", count=1000):
            redis.delete(key)
        redis.close()
    return run.statuses, counts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--jobs", type=int, default=300)
    parser.add_argument("--redis-url", default="redis://127.0.0.1:6379/0")
    args = parser.parse_args()
    for kind in ("queued", "naive"):
        statuses, counts = measure(kind, args.jobs, args.redis_url)
        total = sum(counts.values())
        print(f"{kind}: {args.jobs} jobs {dict(statuses)}, {total} commands, "
              f"{total / args.jobs:.1f} a job")
        for name, n in counts.most_common():
            if n / args.jobs >= 0.05:
                print(f"  {name:<28} {n / args.jobs:6.2f} a job")


if __name__ == "__main__":
    main()
