"""Worker memory over many consecutive plans: the resident set of a real service worker.

Starts the service with one worker on loopback, sends ``--plans`` plans through
``POST /v1/plan`` (a rotation of maps and settings: few and many discs, both penalties,
smoothness and safety terms), and prints the worker's RSS after the first plan, after the
warm-up, and at checkpoints up to the last, with the growth from warm-up to end.

Run: python -m tests.bench.bench_memory [--plans 1000]
"""

from __future__ import annotations

import argparse
import time

import httpx

from planner.experiments.paths import load_map
from tests.hard_maps import SUITE
from tests.maps import CASE1_OBSTACLES, field_map
from tests.servers import start_server, stop_server

WARM_UP = 20


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError(f"no VmRSS for {pid}")


def workload() -> list[dict]:
    small = {"population": 30, "iterations": 40}
    hard = {name: m for name, m, _ in SUITE}
    maps = [field_map(CASE1_OBSTACLES), load_map("case1"), hard["clutter-30"],
            hard["wall-with-door"]]
    # (algorithm and search are fields of the request, the rest are settings)
    variants = [({}, {}), ({"search": "2d"}, {"penalty": "flat"}),
                ({}, {"smoothness_weight": 0.5, "safety_weight": 0.5, "safety_margin": 1.0}),
                ({"algorithm": "pso"}, {})]
    return [{"map": m, **top, "settings": {**small, **s}} for m in maps for top, s in variants]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--plans", type=int, default=1000)
    args = parser.parse_args()
    bodies = workload()
    server = start_server(PLANNER_WORKERS="1")
    checkpoints = {1, WARM_UP, args.plans // 4, args.plans // 2, args.plans}
    rows = []
    try:
        (pid,) = server.worker_pids()
        t0 = time.perf_counter()
        with httpx.Client(base_url=server.url, timeout=120) as c:
            for k in range(1, args.plans + 1):
                body = bodies[k % len(bodies)]
                body["settings"]["seed"] = k
                r = c.post("/v1/plan", json=body)
                if r.status_code != 200:
                    raise SystemExit(f"plan {k} answered {r.status_code}: {r.text}")
                if k in checkpoints:
                    rows.append((k, rss_mib(pid)))
        elapsed = time.perf_counter() - t0
    finally:
        stop_server(server)
    print(f"one worker, {args.plans} plans through POST /v1/plan in {elapsed:.0f} s "
          f"({len(bodies)} map x settings combinations in turn)\n")
    print("| plans done | worker RSS MiB |")
    print("|---|---|")
    for k, rss in rows:
        print(f"| {k} | {rss:.1f} |")
    warm = dict(rows)[WARM_UP]
    print(f"\ngrowth from plan {WARM_UP} to plan {args.plans}: {rows[-1][1] - warm:+.1f} MiB")


if __name__ == "__main__":
    main()
