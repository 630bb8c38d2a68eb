"""Small jobs per second: shared mode (one API replica, two one-process worker nodes on
Redis) against the embedded mode with two workers, on the same machine.

Each run submits ``--jobs`` small plans at once to POST /v1/plan and times them to the
last answer; both deployments run side by side and the rounds alternate between them.

Run: python -m tests.bench.bench_scaleout [--jobs N] [--rounds N] [--redis URL]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics

import redis

from tests.maps import CASE1_OBSTACLES, field_map
from tests.redis_help import delete_prefix, fresh_prefix
from tests.servers import plans_per_second, start_node, start_server, stop_server, wait_workers

SMALL = {"population": 50, "iterations": 200, "seed": 1}
BODY = {"map": field_map(CASE1_OBSTACLES), "settings": SMALL}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--jobs", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--redis", default="redis://127.0.0.1:6379/0")
    args = parser.parse_args()
    quiet = {"PLANNER_LOG_LEVEL": "warning", "PLANNER_JOBS__MAX_QUEUE": "1000"}
    prefix = fresh_prefix()
    env = {**quiet, "PLANNER_REDIS_URL": args.redis, "PLANNER_SHARED__REDIS_PREFIX": prefix}
    started = []
    try:
        embedded = start_server(PLANNER_WORKERS="2", **quiet)
        started.append(embedded)
        started += [start_node(PLANNER_WORKERS="1", **env) for _ in range(2)]
        api = start_server(PLANNER_WORKERS="0", **env)
        started.append(api)
        wait_workers(embedded.url, 2)
        wait_workers(api.url, 2)
        rates: dict[str, list[float]] = {"embedded": [], "shared": []}
        for url in (embedded.url, api.url):  # warm-up: first plans, allocator, caches
            asyncio.run(plans_per_second(url, BODY, max(4, args.jobs // 4)))
        # Rounds alternate between the modes, so load from elsewhere hits both alike.
        for _ in range(args.rounds):
            rates["embedded"].append(asyncio.run(plans_per_second(embedded.url, BODY, args.jobs)))
            rates["shared"].append(asyncio.run(plans_per_second(api.url, BODY, args.jobs)))
    finally:
        for process in started:
            stop_server(process)
        delete_prefix(redis.Redis.from_url(args.redis), prefix)

    local, shared = (statistics.median(rates[m]) for m in ("embedded", "shared"))
    print(f"{args.jobs} small plans ({SMALL['population']} agents x {SMALL['iterations']} "
          f"iterations) at once via POST /v1/plan, median of {args.rounds} alternating "
          "rounds:\n")
    print("| mode | workers | small plans/s | rounds |")
    print("|---|---|---|---|")
    print(f"| embedded | 2 processes in one service | {local:.1f} | "
          f"{', '.join(f'{r:.1f}' for r in rates['embedded'])} |")
    print(f"| shared (Redis) | 2 nodes x 1 process, 1 API replica | {shared:.1f} | "
          f"{', '.join(f'{r:.1f}' for r in rates['shared'])} |")
    print(f"\nshared / embedded: {shared / local:.2f}")


if __name__ == "__main__":
    main()
