"""Load: 500 small jobs at once from several keyed clients against a real uvicorn; none is
lost, all succeed, and throughput under that overload keeps up with queue-sized bursts."""

from __future__ import annotations

import asyncio
import time
from dataclasses import dataclass

import pytest
from planner_client import AsyncPlannerClient

from tests.maps import CASE1_OBSTACLES, field_map
from tests.servers import start_server, stop_server

CLIENTS = [f"robot-cell-{i}" for i in range(5)]
KEYS = {name: f"{name}-key-{i:02d}-0123456789abcdef" for i, name in enumerate(CLIENTS)}
JOBS = 500
ROUNDS = 2
MAX_QUEUE = 128
BURST = 125  # what the queue holds with every client's share: 5 x 25 < 128
# As an operator would set it for a fleet of five cells each sending up to 100 jobs at
# once: a share of a fifth of the queue each (so no cell crowds out the others) and a
# rate limit above what retries and event streams of 100 jobs ask for.
SETTINGS = {
    "PLANNER_WORKERS": "2",
    "PLANNER_JOBS__MAX_QUEUE": str(MAX_QUEUE),
    "PLANNER_JOBS__QUEUE_SHARE": "0.2",
    "PLANNER_ACCESS__RATE_LIMIT_PER_S": "500",
    "PLANNER_ACCESS__RATE_LIMIT_BURST": "500",
    "PLANNER_ACCESS__API_KEYS": ",".join(f"{n}:{k}" for n, k in KEYS.items()),
}
SMALL = {"population": 30, "iterations": 60}


@dataclass(frozen=True)
class Run:
    seconds: float
    statuses: dict[str, str]  # job id -> final status

    @property
    def throughput(self) -> float:
        return len(self.statuses) / self.seconds


async def one_job(client: AsyncPlannerClient, seed: int) -> tuple[str, str]:
    job = await client.submit(field_map(CASE1_OBSTACLES), settings={**SMALL, "seed": seed})
    done = await client.wait(job.id, timeout=120)
    return job.id, done.status


async def run_jobs(url: str, seeds: list[int], burst: int | None) -> Run:
    """All ``seeds`` as jobs spread over the clients: at once, or ``burst`` at a time."""
    # A fleet's client, set to follow the service's refusals to the millisecond: the
    # default backoff (0.5 s) floors every wait for clients of few retries.
    clients = [AsyncPlannerClient(url, api_key=KEYS[n], retries=1000, backoff=0.01,
                                  max_retry_wait=30) for n in CLIENTS]
    try:
        started = time.perf_counter()
        results: list[tuple[str, str]] = []
        step = burst or len(seeds)
        for first in range(0, len(seeds), step):
            chunk = seeds[first:first + step]
            results += await asyncio.gather(*(one_job(clients[i % len(clients)], seed)
                                              for i, seed in enumerate(chunk, first)))
        return Run(time.perf_counter() - started, dict(results))
    finally:
        for c in clients:
            await c.aclose()


@pytest.fixture(scope="module")
def fleet_server():
    server = start_server(**SETTINGS)
    try:
        yield server
    finally:
        stop_server(server)


def test_500_jobs_at_once_keep_the_burst_throughput(fleet_server):
    asyncio.run(run_jobs(fleet_server.url, list(range(20)), burst=None))  # warm the workers
    # Two rounds of each, alternating, and the best of each compared: the machine's other
    # load comes and goes, and the least disturbed run of each kind is the fair measure.
    runs: dict[str, list[Run]] = {"bursts": [], "flood": []}
    for round_ in range(ROUNDS):
        seeds = list(range(round_ * JOBS, (round_ + 1) * JOBS))
        runs["bursts"].append(asyncio.run(run_jobs(fleet_server.url, seeds, burst=BURST)))
        runs["flood"].append(asyncio.run(run_jobs(fleet_server.url, seeds, burst=None)))
    for kind, done in runs.items():
        print(f"{kind}: " + ", ".join(f"{r.throughput:.1f} jobs/s ({r.seconds:.1f} s)"
                                      for r in done))
        for run in done:
            assert len(run.statuses) == JOBS  # none lost
            assert set(run.statuses.values()) == {"succeeded"}
    best = {kind: max(r.throughput for r in done) for kind, done in runs.items()}
    # 71-92 % in runs on this 2-core machine, where the test's five clients (one Python
    # process, 500 coroutines) share the cores with the service's workers; 97 % and 57 %
    # on 2026-12-25, the bursts at 72 and 107 jobs/s, the flood at 70 and 61: the flood's
    # waits on its 429s, not the workers, set its pace, so a faster machine lowers the share.
    assert best["flood"] >= 0.5 * best["bursts"], best
