"""Load: one fleet manager's many small jobs against a real service on loopback, embedded
and in shared mode (the real Redis): sent naively (50 requests in flight, Retry-After
honoured, polls once a second) or with the client's submit_many and as_completed, none is
lost or stuck, every one succeeds, and the throughput keeps near what the same service
reaches with every job queued at once, as the client sees it and by the service's own
clock (tests/bench/bench_fleet.py prints the figures)."""

from __future__ import annotations

import pytest

from tests.bench.bench_fleet import measure
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip

JOBS = 300  # bench_fleet runs 500; 300 keep the suite's time down
# Shares of the queued throughput each way must keep (docs/benchmarks.md has the figures,
# bench_fleet 500 jobs). The queued way ends 300 jobs in under 3 s, so the naive client's
# polls once a second weigh heavily on what it sees; with it on aiohttp, one run gave, as
# seen, naive 0.76 and batch 1.00 embedded; naive 0.82 and batch 0.89 in shared mode,
# where the API process's own CPU per request (its Redis round trips) is the limit, and
# on slower days the naive client kept 0.56 there. Since the client's as_completed gets
# each job with its ended event (2026-12-24), the queued way ends 300 jobs embedded in
# 1.5-1.9 s (162-203 jobs/s in three runs), and a client polling once a second sees at
# most about 0.6 of that: 0.57-0.66 in those runs, 0.45 in a CI run. Each way runs once, one
# after another, and this machine's pace swings within minutes: in a CI run of 2026-12-25
# the queued way ended 300 jobs at 250 jobs/s and batch, right after it, at 139 (0.56 seen,
# 0.58 served), where a local run of bench_fleet that day had batch at 0.99 and 1.24.
LEAST_SHARE = {"embedded": {"queued": 1.0, "batch": 0.45, "naive": 0.35},
               "shared": {"queued": 1.0, "batch": 0.5, "naive": 0.3}}
# The same share by the service's own clock (the last job's finished_at), which a client's
# polls once a second do not blur: in the same run, embedded naive 1.08 and batch 1.32,
# shared 0.88 and 1.15; on a day this machine ran at a third of its usual speed (64 jobs/s
# queued) the naive client was served 0.53 in shared mode, its Redis round trips on the
# cores the workers use. Against the faster queued way embedded, naive 0.77-0.88 in the
# three runs above and 0.62 in the CI run.
LEAST_SERVED = {"embedded": {"batch": 0.45, "naive": 0.5},
                "shared": {"batch": 0.6, "naive": 0.4}}


@pytest.fixture(params=["embedded", "shared"])
def mode(request):
    if request.param == "embedded":
        yield "embedded", {}
        return
    redis, prefix = redis_or_skip(), fresh_prefix()
    try:
        yield "shared", {"PLANNER_REDIS_URL": REDIS_URL, "PLANNER_SHARED__REDIS_PREFIX": prefix}
    finally:
        delete_prefix(redis, prefix)
        redis.close()


def test_one_client_gets_the_services_throughput(mode):
    name, env = mode
    # A second round only if the first misses a floor, and the floors must hold within
    # one round: this machine's pace swings within minutes (the CI run above). (bench_fleet
    # keeps each way's best of two rounds apart; a round's ways here are measured together.)
    for _ in range(2):
        runs = {kind: measure(kind, JOBS, **env) for kind in ("queued", "naive", "batch")}
        for kind, run in runs.items():
            assert sum(run.statuses.values()) == JOBS, (kind, run.statuses)  # none lost
            assert run.statuses["succeeded"] == JOBS, (kind, run.statuses)
        print({kind: f"{run.jobs_per_s():.1f} jobs/s seen, {run.served_per_s():.1f} served"
               for kind, run in runs.items()})
        low = _below_floors(name, runs)
        if not low:
            break
    assert not low, low


def _below_floors(mode: str, runs: dict) -> list[str]:
    """The ways whose share of the queued way's throughput, as seen and as served, is below
    its floor in ``mode``."""
    low = []
    for floors, how, rate in ((LEAST_SHARE, "seen", lambda r: r.jobs_per_s()),
                              (LEAST_SERVED, "served", lambda r: r.served_per_s())):
        for kind, least in floors[mode].items():
            share = rate(runs[kind]) / rate(runs["queued"])
            if share < least:
                low.append(f"{kind} {how}: {share:.2f} of queued < {least}")
    return low
