"""What /readyz, /metrics and a 429 pay to count live workers in shared mode, against the
size of the keyspace: the node set's range read next to a SCAN for the node keys.

Fills ``--keys`` job-like keys under a fresh prefix (deleted afterwards), beats two nodes,
and prints the median time of each read over ``--reads`` calls.

Run: python -m tests.bench.bench_live_workers [--keys N] [--reads N] [--redis URL]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time

import redis
from redis.asyncio import Redis

from service.queue import NodeBeat
from service.settings import ServiceSettings
from service.shared import connect
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix


async def median_ms(read, reads: int) -> float:
    times = []
    for _ in range(reads):
        t0 = time.perf_counter()
        await read()
        times.append((time.perf_counter() - t0) * 1000)
    return statistics.median(times)


async def measure(url: str, prefix: str, reads: int) -> tuple[float, float]:
    settings = ServiceSettings(redis_url=url, shared={"redis_prefix": prefix, "heartbeat_s": 30})
    store, queue = connect(settings)
    scanner = Redis.from_url(url, decode_responses=True)
    try:
        await queue.keep("node-a", [], NodeBeat("node-a", 2, 1))
        await queue.keep("node-b", [], NodeBeat("node-b", 1, 0))
        assert await queue.live_workers() == (3, 1)

        async def scan() -> None:
            keys = [k async for k in scanner.scan_iter(match=f"{prefix}:node:*", count=100)]
            await scanner.mget(keys)

        return await median_ms(queue.live_workers, reads), await median_ms(scan, reads)
    finally:
        await scanner.aclose()
        await store.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keys", type=int, default=100_000)
    parser.add_argument("--reads", type=int, default=20)
    parser.add_argument("--redis", default=REDIS_URL)
    args = parser.parse_args()
    sync = redis.Redis.from_url(args.redis)
    prefix = fresh_prefix()
    try:
        with sync.pipeline(transaction=False) as pipe:
            for i in range(args.keys):
                pipe.set(f"{prefix}:job:{i:08d}", "x")
                if i % 10_000 == 9_999:
                    pipe.execute()
            pipe.execute()
        total = sync.dbsize()
        node_set, scan = asyncio.run(measure(args.redis, prefix, args.reads))
        print(f"keys in the database: {total:,}")
        print(f"live_workers (node set, ZRANGEBYSCORE): median {node_set:.2f} ms")
        print(f"a SCAN of the keyspace for node keys:   median {scan:.2f} ms")
    finally:
        delete_prefix(sync, prefix)
        sync.close()


if __name__ == "__main__":
    main()
