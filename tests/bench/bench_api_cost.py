"""The API process's own CPU per request: a GET of a finished job and a POST of a small job,
on a real service (its worker processes' CPU not counted).

The service runs with 2 workers and no rate limit; a client of 20 connections sends the
requests (3,000 GETs after 200 to warm up, then 400 POSTs of 30 agents x 50 iterations on
the 7-disc map). The API's CPU seconds come from /proc (user + system of the service's own
process), so the client's CPU and the machine's other load do not count.

With ``--redis-url`` the service runs in shared mode on that Redis (its jobs, queue and rate
buckets there), under a key prefix of its own that is deleted afterwards; ``--rate-limited``
keeps the rate limits on (reads have a bucket of their own), with buckets deep enough never
to refuse the run; in shared mode each then costs a Redis round trip a request.

Run: python -m tests.bench.bench_api_cost [--gets N] [--posts N] [--redis-url URL]
     [--rate-limited]
"""

from __future__ import annotations

import argparse
import asyncio
import time
import uuid

import httpx
from redis import Redis

from tests.bench.bench_fleet import cpu_seconds, job_body
from tests.redis_help import delete_prefix
from tests.servers import start_server, stop_server


async def measure(url: str, pid: int, gets: int, posts: int) -> None:
    limits = httpx.Limits(max_connections=20)
    async with httpx.AsyncClient(base_url=url, timeout=60, limits=limits) as client:
        job_id = (await client.post("/v1/jobs", json=job_body(0))).json()["id"]
        while (await client.get(f"/v1/jobs/{job_id}")).json()["status"] != "succeeded":
            await asyncio.sleep(0.05)
        lanes = asyncio.Semaphore(20)

        async def get() -> None:
            async with lanes:
                (await client.get(f"/v1/jobs/{job_id}")).raise_for_status()

        async def post(seed: int) -> None:
            async with lanes:
                (await client.post("/v1/jobs", json=job_body(seed))).raise_for_status()

        await asyncio.gather(*(get() for _ in range(200)))
        cpu, wall = cpu_seconds(pid), time.perf_counter()
        await asyncio.gather(*(get() for _ in range(gets)))
        cpu, wall = cpu_seconds(pid) - cpu, time.perf_counter() - wall
        print(f"GET a finished job: {cpu / gets * 1e6:.0f} us of API CPU a request "
              f"({gets / wall:.0f} requests/s)")
        cpu = cpu_seconds(pid)
        await asyncio.gather(*(post(seed) for seed in range(1, posts + 1)))
        print(f"POST a small job:   {(cpu_seconds(pid) - cpu) / posts * 1e6:.0f} us of API CPU "
              "a request")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--gets", type=int, default=3000)
    parser.add_argument("--posts", type=int, default=400)
    parser.add_argument("--redis-url", help="shared mode on this Redis")
    parser.add_argument("--rate-limited", action="store_true",
                        help="keep the default rate limits")
    args = parser.parse_args()
    env = {"PLANNER_WORKERS": "2", "PLANNER_JOBS__MAX_QUEUE": str(args.posts + 100)}
    if args.rate_limited:
        # Buckets deep enough never to refuse this run: their cost is what is measured.
        env.update(PLANNER_ACCESS__READ_RATE_LIMIT_BURST=str(args.gets + 300),
                   PLANNER_ACCESS__RATE_LIMIT_BURST=str(args.posts + 10))
    else:
        env["PLANNER_ACCESS__RATE_LIMIT_PER_S"] = "0"
    prefix = f"bench-api-cost-{uuid.uuid4().hex[:8]}"
    if args.redis_url:
        env.update(PLANNER_REDIS_URL=args.redis_url, PLANNER_SHARED__REDIS_PREFIX=prefix)
    server = start_server(**env)
    try:
        asyncio.run(measure(server.url, server.process.pid, args.gets, args.posts))
    finally:
        stop_server(server)
        if args.redis_url:
            redis = Redis.from_url(args.redis_url)
            delete_prefix(redis, prefix)
            redis.close()


if __name__ == "__main__":
    main()
