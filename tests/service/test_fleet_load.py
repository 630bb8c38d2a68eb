"""Load: one fleet manager's many small jobs against a real service on loopback, embedded
and in shared mode (the real Redis): sent naively (50 requests in flight, Retry-After
honoured, polls once a second) or with the client's submit_many and as_completed, none is
lost or stuck, every one succeeds, and the throughput keeps near what the same service
reaches with every job queued at once (tests/bench/bench_fleet.py prints the figures)."""

from __future__ import annotations

import pytest

from tests.bench.bench_fleet import measure
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip

JOBS = 300  # bench_fleet runs the 500; 300 keep the suite's time down
# Shares of the queued throughput each way must keep (docs/benchmarks.md has the figures).
# The batch client costs the machine little and keeps 82-92 %. The naive client's own
# httpx process burns a core on this 2-core machine (20 s of CPU in a 23 s run), so its
# share says more about the client than the service: it is held only above the tenth
# of the service a lone client got before the queue's fairness left no slot idle.
LEAST_SHARE = {"queued": 1.0, "batch": 0.6, "naive": 0.3}


@pytest.fixture(params=["embedded", "shared"])
def mode(request):
    if request.param == "embedded":
        yield {}
        return
    redis, prefix = redis_or_skip(), fresh_prefix()
    try:
        yield {"PLANNER_REDIS_URL": REDIS_URL, "PLANNER_REDIS_PREFIX": prefix}
    finally:
        delete_prefix(redis, prefix)
        redis.close()


def test_one_client_gets_the_services_throughput(mode):
    runs = {kind: measure(kind, JOBS, **mode) for kind in ("queued", "naive", "batch")}
    for kind, run in runs.items():
        assert sum(run.statuses.values()) == JOBS, (kind, run.statuses)  # none lost
        assert run.statuses["succeeded"] == JOBS, (kind, run.statuses)
    yardstick = runs["queued"].jobs_per_s()
    shares = {kind: run.jobs_per_s() / yardstick for kind, run in runs.items()}
    print({kind: f"{run.jobs_per_s():.1f} jobs/s" for kind, run in runs.items()})
    assert all(shares[kind] >= least for kind, least in LEAST_SHARE.items()), shares
