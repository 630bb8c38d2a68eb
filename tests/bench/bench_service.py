"""Service overhead and throughput against a real uvicorn on a loopback port.

Prints the latency of a tiny plan through POST /v1/plan against the same planner.plan call
in-process (median of many, and the ratio), and the throughput of many concurrent small
jobs against the pool size. Then the paper's setting (300 x 300, 1-D, 3 nodes, the 7-disc
case-1 layout) in-process and as a job: POST /v1/jobs until its SSE ``result`` event.

Run: python -m tests.bench.bench_service [--requests N] [--jobs N] [--paper N] [--threads N]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import time

import httpx
from httpx_sse import connect_sse

from planner import plan
from planner.experiments.paths import load_map
from planner.runtime import prepare_process
from tests.maps import CASE1_OBSTACLES, field_map
from tests.servers import plans_per_second, start_server, stop_server

TINY = {"population": 10, "iterations": 10, "seed": 1}
SMALL = {"population": 50, "iterations": 200, "seed": 1}
PAPER = {"nodes": 3, "seeding": "none", "population": 300, "iterations": 300,
         "stall_iterations": 0}


def latency(url: str, n: int) -> tuple[float, float]:
    body = {"map": field_map(CASE1_OBSTACLES), "settings": TINY}
    direct, served = [], []
    for _ in range(n):
        t0 = time.perf_counter()
        plan(body["map"], TINY)
        direct.append(time.perf_counter() - t0)
    with httpx.Client(base_url=url, timeout=30) as c:
        for _ in range(n):
            t0 = time.perf_counter()
            r = c.post("/v1/plan", json=body)
            served.append(time.perf_counter() - t0)
            r.raise_for_status()
    return statistics.median(direct), statistics.median(served)


def paper_job(url: str, n: int, threads: int) -> tuple[float, float]:
    """Median seconds of the paper's setting in-process on ``threads`` threads and as a job
    (submit to result)."""
    m = load_map("case1")
    direct, served = [], []
    for seed in range(n):
        t0 = time.perf_counter()
        plan(m, {**PAPER, "search": "1d", "seed": seed}, threads=threads)
        direct.append(time.perf_counter() - t0)
    with httpx.Client(base_url=url, timeout=60) as c:
        for seed in range(n):
            t0 = time.perf_counter()
            r = c.post("/v1/jobs", json={"map": m, "search": "1d",
                                         "settings": {**PAPER, "seed": seed}})
            r.raise_for_status()
            with connect_sse(c, "GET", f"/v1/jobs/{r.json()['id']}/events") as source:
                last = [sse.event for sse in source.iter_sse()][-1]
            served.append(time.perf_counter() - t0)
            assert last == "result", last
    return statistics.median(direct), statistics.median(served)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--jobs", type=int, default=40)
    parser.add_argument("--paper", type=int, default=5, help="paper-setting runs each way")
    parser.add_argument("--threads", type=int, default=1,
                        help="threads of the paper-setting plans, in-process and in the worker")
    args = parser.parse_args()
    prepare_process()
    pools = sorted({1, os.cpu_count() or 1})
    print("| pool | tiny plan in-process ms | via POST /v1/plan ms | ratio | "
          "small plans/s (concurrent) |")
    print("|---|---|---|---|---|")
    for workers in pools:
        # One client sending as fast as it can: no per-client rate limit to measure.
        server = start_server(PLANNER_WORKERS=str(workers), PLANNER_JOBS__MAX_QUEUE="1000",
                              PLANNER_LOG_LEVEL="warning", PLANNER_ACCESS__RATE_LIMIT_PER_S="0")
        try:
            direct, served = latency(server.url, args.requests)
            rate = asyncio.run(plans_per_second(
                server.url, {"map": field_map(CASE1_OBSTACLES), "settings": SMALL}, args.jobs))
        finally:
            stop_server(server)
        print(f"| {workers} | {direct * 1e3:.2f} | {served * 1e3:.2f} | {served / direct:.1f} | "
              f"{rate:.1f} |")
    one = time.perf_counter()
    plan(field_map(CASE1_OBSTACLES), SMALL)
    print(f"\none small plan in-process: {(time.perf_counter() - one) * 1e3:.1f} ms")
    server = start_server(PLANNER_WORKERS="1", PLANNER_LOG_LEVEL="warning",
                          PLANNER_POOL__WORKER_THREADS=str(args.threads))
    try:
        direct, served = paper_job(server.url, args.paper, args.threads)
    finally:
        stop_server(server)
    print(f"paper setting (300 x 300, 1-D, 3 nodes, 7 discs), {args.threads} thread(s), "
          f"median of {args.paper}: "
          f"in-process {direct:.3f} s, as a job through HTTP {served:.3f} s")


if __name__ == "__main__":
    main()
