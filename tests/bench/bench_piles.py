"""Memory and time when a request's discs pile on each other (tests/generated_piles.py).

For each class (one 20 x 20 block, one disc 10,000 times, discs nested, an occupancy grid's
walls as discs, discs far larger than the map), starts a fresh service with one worker on
its default limits and sends one sync ``POST /v1/plan`` of COUNT discs (2 agents x 150
iterations, the size of request that once took a worker to its memory ceiling). Prints the
answer, the discs the planner kept, the request's wall time and the worker's peak resident
memory (VmHWM) before and after.

Run: python -m tests.bench.bench_piles [--count N]
"""

from __future__ import annotations

import argparse
import json
import time

import httpx

from tests.bench.bench_worst_request import peak_rss_mib
from tests.generated_piles import CLASSES, pile
from tests.servers import start_server, stop_server


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=10_000)
    args = parser.parse_args()
    print(f"{args.count:,} discs per map, 2 agents x 150 iterations, one sync plan per class")
    print(f"{'class':<10} {'answer':>7} {'kept':>6} {'request kB':>10} {'time s':>7} "
          f"{'worker MiB ready -> peak':>25}")
    for name in CLASSES:
        body = {"map": pile(name, args.count),
                "settings": {"population": 2, "iterations": 150, "seed": 1,
                             "stall_iterations": 0}}
        size = len(json.dumps(body)) / 1e3
        server = start_server(PLANNER_WORKERS="1")
        try:
            (worker,) = server.worker_pids()
            ready = peak_rss_mib(worker)
            with httpx.Client(base_url=server.url, timeout=120) as client:
                t0 = time.perf_counter()
                reply = client.post("/v1/plan", json=body)
                elapsed = time.perf_counter() - t0
            peak = peak_rss_mib(worker)
        finally:
            stop_server(server)
        if reply.status_code == 200:
            result = reply.json()
            answer = "clear" if result["feasible"] else "blocked"
            kept = str(result["scene"]["discs"])
        else:
            answer, kept = str(reply.status_code), "-"
        print(f"{name:<10} {answer:>7} {kept:>6} {size:>10.0f} {elapsed:>7.2f} "
              f"{ready:>14.0f} -> {peak:.0f}")


if __name__ == "__main__":
    main()
