"""Memory and responsiveness under the heaviest plan the default limits allow.

Starts a real service on its default limits (one worker), submits the largest job they
admit: MAX_OBSTACLES discs in clusters, the most agents that MAX_PATH_SAMPLES allows for
the longest paths the limits allow (MAX_NODES nodes x MAX_SAMPLES_PER_SEGMENT samples),
with progress paths; polls /healthz while it runs, then prints the peak resident memory
(VmHWM) of the service process and of the worker, and the /healthz latencies.

Run: python -m tests.bench.bench_worst_request [--iterations N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import httpx
import numpy as np

from service.settings import ServiceSettings
from tests.maps import field_map
from tests.servers import start_server, stop_server


def peak_rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        line = next(line for line in f if line.startswith("VmHWM:"))
    return int(line.split()[1]) / 1024


def clustered(count: int, seed: int = 0) -> list[tuple[float, float, float]]:
    """``count`` small discs in clusters over a 1 km field, clear of the two corners."""
    rng = np.random.default_rng(seed)
    centres = rng.uniform(50, 950, (40, 2))
    points = centres[rng.integers(0, 40, count)] + rng.normal(0, 15, (count, 2))
    points = np.clip(points, 20, 980)
    return [(float(x), float(y), 1.0) for x, y in points]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--iterations", type=int, default=20)
    args = parser.parse_args()
    limits = ServiceSettings().limits
    nodes, samples = limits.max_nodes, limits.max_samples_per_segment
    population = min(limits.max_population,
                     limits.max_path_samples // ((nodes + 1) * samples + 1))
    body = {"map": field_map(clustered(limits.max_obstacles), start=(5, 5), goal=(995, 995),
                             robot_radius=0.5, bounds=(0, 1000, 0, 1000)),
            "search": "2d", "progress_path": True,
            "settings": {"population": population, "iterations": args.iterations,
                         "nodes": nodes, "samples_per_segment": samples, "seed": 1,
                         "stall_iterations": 0}}
    server = start_server(PLANNER_WORKERS="1")
    try:
        (worker,) = server.worker_pids()
        before = peak_rss_mib(worker)
        with httpx.Client(base_url=server.url, timeout=60) as c:
            t0 = time.perf_counter()
            job = c.post("/v1/jobs", json=body)
            job.raise_for_status()
            job_id, pings = job.json()["id"], []
            while True:
                p0 = time.perf_counter()
                c.get("/healthz").raise_for_status()
                pings.append(time.perf_counter() - p0)
                status = c.get(f"/v1/jobs/{job_id}").json()["status"]
                if status not in ("queued", "running"):
                    break
                time.sleep(0.05)
            elapsed = time.perf_counter() - t0
        print(f"request: {limits.max_obstacles:,} discs, population {population}, "
              f"{nodes} nodes x {samples} samples, {args.iterations} iterations, 2-D; "
              f"job {status} in {elapsed:.1f} s")
        print(f"worker peak RSS: {before:.0f} MiB ready -> {peak_rss_mib(worker):.0f} MiB")
        print(f"service process peak RSS: {peak_rss_mib(server.process.pid):.0f} MiB")
        print(f"/healthz during the job: median {1e3 * statistics.median(pings):.1f} ms, "
              f"max {1e3 * max(pings):.1f} ms over {len(pings)} requests")
    finally:
        stop_server(server)


if __name__ == "__main__":
    main()
