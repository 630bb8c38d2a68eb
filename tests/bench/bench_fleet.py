"""One fleet manager at full speed: 500 small jobs from one client, three ways.

- ``queued``: the yardstick. A service with room for every job and no rate limit
  (MAX_QUEUE=600, RATE_LIMIT_PER_S=0): all 500 queued at once (``submit_many``, five
  batches), then followed to their ends (``as_completed``).
- ``naive``: the default service and a client written without this project's client
  (aiohttp, or httpx with ``--naive-http httpx``): 50 requests in flight, every 429 waited
  out as its Retry-After says, each pending job polled about once a second (a 429 on a
  poll waited out too).
- ``batch``: the default service and this project's client: ``submit_many`` (batches of
  100, resending what the queue refused) and ``as_completed`` over ``GET /v1/events``.

Every service runs its workers at nice 5 (PLANNER_POOL__WORKER_NICE), as the figures in
docs/benchmarks.md were taken.

Each job is 30 agents x 50 iterations on the 7-disc map (under 50 ms of work). Prints, per
way, the seconds until every job was accepted, until the service had ended the last job
(its ``finished_at``), and until the client had seen every end; the jobs a second and the
share of the yardstick, both as the service served them and as the client saw them; the
CPU seconds the API process (its workers apart) and this client spent; and any job that
did not succeed. A client that polls once a second sees an end up to a second
after it, which on a run of a few seconds is a large share of the client's figure.

With ``--redis-url``, each service runs in shared mode on that Redis, under a key prefix of
its own that is deleted afterwards.

Run: python -m tests.bench.bench_fleet [--jobs N] [--rounds R] [--redis-url redis://...]
     [--naive-http aiohttp|httpx]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import os
import time
import uuid
from collections import Counter
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from datetime import UTC, datetime

import aiohttp
import httpx
from planner_client import Job, PlannerClient
from redis import Redis

from tests.maps import field_map
from tests.servers import start_server, stop_server

SEVEN_DISCS = [(50, 50, 10), (35, 60, 6), (65, 38, 7), (30, 30, 5), (70, 70, 6), (20, 55, 4),
               (80, 45, 5)]
FINISHED = ("succeeded", "failed", "cancelled")
YARDSTICK = {"PLANNER_JOBS__MAX_QUEUE": "600", "PLANNER_ACCESS__RATE_LIMIT_PER_S": "0"}


def job_body(seed: int) -> dict:
    return {"map": field_map(SEVEN_DISCS),
            "settings": {"population": 30, "iterations": 50, "seed": seed}}


@dataclass(frozen=True)
class Run:
    accepted_s: float
    served_s: float  # until the service ended the last job
    done_s: float  # until the client had seen every end
    statuses: Counter
    # CPU seconds over the run: the API process's own (its workers apart), this client's.
    api_cpu_s: float = 0.0
    client_cpu_s: float = 0.0

    def jobs_per_s(self) -> float:
        return sum(self.statuses.values()) / self.done_s

    def served_per_s(self) -> float:
        return sum(self.statuses.values()) / self.served_s


class Clock:
    """Seconds since the run began, on this clock and on the service's (the same host's
    wall clock, read from a job's ``finished_at``)."""

    def __init__(self) -> None:
        self.wall, self.perf = datetime.now(UTC), time.perf_counter()

    def now(self) -> float:
        return time.perf_counter() - self.perf

    def since(self, stamp: str) -> float:
        return (datetime.fromisoformat(stamp) - self.wall).total_seconds()


async def naive(url: str, jobs: int, in_flight: int = 50, http: str = "aiohttp") -> Run:
    """The naive fleet manager: ``in_flight`` requests at most, Retry-After honoured, on
    aiohttp (or ``http="httpx"``).

    The client shares the service's two cores here, so its own CPU is taken from the
    workers being measured: over 500 jobs httpx spends several times aiohttp's (the
    "client CPU s" column; docs/benchmarks.md). A fleet manager on a machine of its own
    costs the service none, so aiohttp is the default."""
    calls = _aiohttp_calls if http == "aiohttp" else _httpx_calls
    accepted: list[float] = []
    async with calls(url, in_flight) as call:
        async def one(seed: int) -> dict:
            job_id = (await call("POST", "/v1/jobs", job_body(seed)))["id"]
            accepted.append(clock.now())
            while True:
                await asyncio.sleep(1.0)
                job = await call("GET", f"/v1/jobs/{job_id}", None)
                if job["status"] in FINISHED:
                    return job

        clock = Clock()
        ended = await asyncio.gather(*(one(s) for s in range(jobs)))
    return Run(max(accepted), max(clock.since(j["finished_at"]) for j in ended),
               clock.now(), Counter(j["status"] for j in ended))


Call = Callable[[str, str, dict | None], Awaitable[dict]]


@contextlib.asynccontextmanager
async def _aiohttp_calls(url: str, in_flight: int) -> AsyncIterator[Call]:
    """A request, at most ``in_flight`` at once, sent again after a 429's Retry-After."""
    limit = asyncio.Semaphore(in_flight)
    connector = aiohttp.TCPConnector(limit=in_flight)
    async with aiohttp.ClientSession(url, connector=connector,
                                     timeout=aiohttp.ClientTimeout(total=60)) as session:
        async def call(method: str, path: str, body: dict | None) -> dict:
            while True:
                async with limit, session.request(method, path, json=body) as response:
                    if response.status != 429:
                        response.raise_for_status()
                        return await response.json()
                    wait = float(response.headers.get("retry-after", "1"))
                await asyncio.sleep(wait)

        yield call


@contextlib.asynccontextmanager
async def _httpx_calls(url: str, in_flight: int) -> AsyncIterator[Call]:
    """As _aiohttp_calls, each request on one of ``in_flight`` one-connection httpx
    clients: one pooled client with 50 connections spends most of its CPU in httpcore's
    pool bookkeeping, which scans every connection for each queued request
    (encode/httpcore#1035)."""
    idle: asyncio.Queue[httpx.AsyncClient] = asyncio.Queue()
    limits = httpx.Limits(max_connections=1, max_keepalive_connections=1)
    lanes = [httpx.AsyncClient(base_url=url, timeout=60, limits=limits)
             for _ in range(in_flight)]
    for lane in lanes:
        idle.put_nowait(lane)

    async def call(method: str, path: str, body: dict | None) -> dict:
        while True:
            lane = await idle.get()
            try:
                response = await lane.request(method, path, json=body)
            finally:
                idle.put_nowait(lane)
            if response.status_code != 429:
                response.raise_for_status()
                return response.json()
            await asyncio.sleep(float(response.headers.get("retry-after", "1")))

    try:
        yield call
    finally:
        for lane in lanes:
            await lane.aclose()


def batch(url: str, jobs: int) -> Run:
    """This project's client: submit_many, then as_completed."""
    with PlannerClient(url, timeout=60) as client:
        clock = Clock()
        outcomes = client.submit_many([job_body(s) for s in range(jobs)], timeout=120)
        accepted = clock.now()
        ids = [o.id for o in outcomes if isinstance(o, Job)]
        ended = list(client.as_completed(ids, timeout=120))
        statuses = Counter(j.status for j in ended)
        statuses["refused"] += len(outcomes) - len(ids)
        return Run(accepted, max(clock.since(j.finished_at) for j in ended), clock.now(),
                   statuses)


def cpu_seconds(pid: int) -> float:
    """User + system CPU of process ``pid`` itself (its children apart)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def measure(kind: str, jobs: int, http: str = "aiohttp", **env: str) -> Run:
    """One run of ``kind`` on a fresh service (``env``: more of its settings; ``http``:
    the naive client's library)."""
    server = start_server(PLANNER_WORKERS="2", PLANNER_POOL__WORKER_NICE="5",
                          **(YARDSTICK if kind == "queued" else {}), **env)
    try:
        warm = [job_body(s) for s in range(20)]
        with PlannerClient(server.url) as client:
            list(client.as_completed([j.id for j in client.submit_many(warm)]))
        api, client = cpu_seconds(server.process.pid), time.process_time()
        run = (asyncio.run(naive(server.url, jobs, http=http)) if kind == "naive"
               else batch(server.url, jobs))
        return dataclasses.replace(run, api_cpu_s=cpu_seconds(server.process.pid) - api,
                                   client_cpu_s=time.process_time() - client)
    finally:
        stop_server(server)


def measure_in(kind: str, jobs: int, redis_url: str | None, http: str) -> Run:
    """``measure``, in shared mode on ``redis_url`` if given (a prefix of its own)."""
    if redis_url is None:
        return measure(kind, jobs, http)
    redis = Redis.from_url(redis_url)
    prefix = f"bench-fleet-{uuid.uuid4().hex[:8]}"
    try:
        return measure(kind, jobs, http, PLANNER_REDIS_URL=redis_url,
                       PLANNER_SHARED__REDIS_PREFIX=prefix)
    finally:
        for key in redis.scan_iter(f"{prefix}:*", count=1000):
            redis.delete(key)
        redis.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--jobs", type=int, default=500)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--redis-url", help="shared mode on this Redis")
    parser.add_argument("--naive-http", choices=("aiohttp", "httpx"), default="aiohttp",
                        help="the naive client's HTTP library")
    args = parser.parse_args()
    mode = f"shared mode on {args.redis_url}" if args.redis_url else "embedded"
    print(f"{args.jobs} jobs from one client, 2 workers, {mode}; best of {args.rounds} rounds; "
          f"the naive client on {args.naive_http}")
    best: dict[str, Run] = {}
    for _ in range(args.rounds):
        for kind in ("queued", "naive", "batch"):
            run = measure_in(kind, args.jobs, args.redis_url, args.naive_http)
            if kind not in best or run.jobs_per_s() > best[kind].jobs_per_s():
                best[kind] = run
    served, seen = best["queued"].served_per_s(), best["queued"].jobs_per_s()
    print(f"{'way':<8} {'accepted s':>10} {'served s':>8} {'jobs/s':>7} {'of queued':>9} "
          f"{'seen s':>7} {'jobs/s':>7} {'of queued':>9} {'API CPU s':>9} {'client CPU s':>12}"
          "  ended")
    for kind, run in best.items():
        print(f"{kind:<8} {run.accepted_s:>10.2f} {run.served_s:>8.2f} "
              f"{run.served_per_s():>7.1f} {run.served_per_s() / served:>9.0%} "
              f"{run.done_s:>7.2f} {run.jobs_per_s():>7.1f} {run.jobs_per_s() / seen:>9.0%} "
              f"{run.api_cpu_s:>9.2f} {run.client_cpu_s:>12.2f}  {dict(run.statuses)}")


if __name__ == "__main__":
    main()
