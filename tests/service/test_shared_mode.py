"""Shared mode with real processes on the real Redis: two API replicas, two worker nodes."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime

import httpx
import pytest

from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip
from tests.servers import (
    LiveNode,
    LiveServer,
    free_port,
    start_node,
    start_server,
    stop_server,
    wait_workers,
)
from tests.service.conftest import API_KEYS, KEYS
from tests.service.test_live import LONG, MEDIUM, read_events, submit, wait_status

FAST = {"PLANNER_EVENTS__PROGRESS_INTERVAL_S": "0.02", "PLANNER_SHARED__HEARTBEAT_S": "0.5",
        "PLANNER_SHARED__CLAIM_IDLE_S": "2", "PLANNER_SHUTDOWN_GRACE_S": "3"}


@dataclass
class Deployment:
    prefix: str
    env: dict[str, str]
    apis: list[LiveServer] = field(default_factory=list)
    nodes: list[LiveNode] = field(default_factory=list)

    def add_node(self) -> LiveNode:
        node = start_node(PLANNER_WORKERS="1", **self.env)
        self.nodes.append(node)
        return node

    def wait_workers(self, count: int, timeout: float = 60) -> None:
        wait_workers(self.apis[0].url, count, timeout)

    def node_running(self, prefix_client) -> LiveNode:
        """The node whose heartbeat says it is busy."""
        for _ in range(50):
            for node in self.nodes:
                if node.process.poll() is not None:
                    continue
                for key in prefix_client.scan_iter(match=f"{self.prefix}:node:*"):
                    name = key.decode().rsplit(":", 1)[1]
                    beat = prefix_client.get(key)
                    if beat and b'"busy": 1' in beat and f"-{node.process.pid}-" in name:
                        return node
            time.sleep(0.1)
        raise TimeoutError("no node reported the job")


def deploy(apis: int = 2, nodes: int = 2, **env: str) -> Deployment:
    prefix = fresh_prefix()
    d = Deployment(prefix, {"PLANNER_REDIS_URL": REDIS_URL, "PLANNER_SHARED__REDIS_PREFIX": prefix,
                            **FAST, **env})
    try:
        for _ in range(nodes):
            d.add_node()
        for _ in range(apis):
            d.apis.append(start_server(PLANNER_WORKERS="0", **d.env))
        d.wait_workers(nodes)
    except Exception:
        undeploy(d, None)
        raise
    return d


def undeploy(d: Deployment, redis_client) -> None:
    for process in [*d.apis, *d.nodes]:
        stop_server(process)
    if redis_client is not None:
        delete_prefix(redis_client, d.prefix)


@pytest.fixture(scope="module")
def redis_client():
    client = redis_or_skip()
    yield client
    client.close()


@pytest.fixture(scope="module")
def pair(redis_client) -> Iterator[Deployment]:
    """Two API replicas (no workers of their own) and two one-process worker nodes."""
    d = deploy(PLANNER_JOBS__MAX_QUEUE="2", PLANNER_JOBS__QUEUE_SHARE="1")
    yield d
    undeploy(d, redis_client)


@pytest.fixture
def own(redis_client, request) -> Iterator[Deployment]:
    """A deployment of a test's own (it kills parts of it); parameters from the marker."""
    marker = request.node.get_closest_marker("deployment")
    d = deploy(**(marker.kwargs if marker else {}))
    yield d
    undeploy(d, redis_client)


def test_any_replica_reads_lists_and_streams_a_job_submitted_on_another(pair):
    a, b = pair.apis
    job = submit(a.url, MEDIUM, progress_path=True)
    events = read_events(b.url, job["id"])
    assert [int(e.id) for e in events] == list(range(1, len(events) + 1))
    assert events[-1].event == "result"
    done = httpx.get(f"{b.url}/v1/jobs/{job['id']}").json()
    assert done["status"] == "succeeded" and done["result"]["seed"] == MEDIUM["seed"]
    listed = httpx.get(f"{b.url}/v1/jobs", params={"limit": 100}).json()["jobs"]
    assert job["id"] in [j["id"] for j in listed]
    again = read_events(a.url, job["id"])
    assert [(e.id, e.event, e.data) for e in again] == [(e.id, e.event, e.data) for e in events]


def test_a_stream_resumed_on_another_replica_gets_exactly_the_missed_events(pair):
    a, b = pair.apis
    job = submit(a.url, {**MEDIUM, "iterations": 3000})
    first = read_events(a.url, job["id"], stop_after=3)
    rest = read_events(b.url, job["id"], last_event_id=int(first[-1].id))
    whole = read_events(b.url, job["id"])
    assert [(e.id, e.data) for e in first + rest] == [(e.id, e.data) for e in whole]
    assert rest[-1].event == "result"


def test_a_cancel_on_another_replica_reaches_the_worker_within_a_second(pair):
    a, b = pair.apis
    job = submit(a.url, LONG)
    wait_status(b.url, job["id"], ("running",))
    t0 = time.monotonic()
    r = httpx.delete(f"{b.url}/v1/jobs/{job['id']}", timeout=10).json()
    assert time.monotonic() - t0 < 1.5
    assert r["status"] == "cancelled" and r["error"]["code"] == "CANCELLED"
    assert r["result"]["cut_short"] == "stopped"  # the best path so far is kept


def test_the_queue_bound_and_429_hold_across_replicas(pair):
    a, b = pair.apis
    ids = []
    try:
        for i in range(8):
            url = (a, b)[i % 2].url
            r = httpx.post(f"{url}/v1/jobs", json={"map": _map(), "settings": LONG}, timeout=10)
            if r.status_code == 429:
                break
            ids.append(r.json()["id"])
            if len(ids) <= 2:
                wait_status(url, ids[-1], ("running",))
        assert r.status_code == 429 and r.json()["code"] == "QUEUE_FULL"
        assert int(r.headers["retry-after"]) >= 1
        assert len(ids) == 2 + 2  # two nodes busy, two queued (PLANNER_JOBS__MAX_QUEUE=2)
        metrics = httpx.get(f"{b.url}/metrics").text
        assert "planner_queue_depth 2.0" in metrics and "planner_workers 2.0" in metrics
    finally:
        for job_id in ids:
            httpx.delete(f"{b.url}/v1/jobs/{job_id}", timeout=10)


@pytest.mark.deployment(nodes=1, PLANNER_ACCESS__API_KEYS=API_KEYS,
                        PLANNER_ACCESS__AUTH_FAILURE_BUDGET="4",
                        PLANNER_ACCESS__READ_RATE_LIMIT_BURST="6",
                        PLANNER_ACCESS__READ_RATE_LIMIT_PER_S="0.01")
def test_rate_limits_and_the_failed_key_throttle_hold_across_replicas(own):
    a, b = own.apis
    alice = {"Authorization": f"Bearer {KEYS['alice']}"}
    # Six reads at once for the deployment, not six a replica.
    codes = [httpx.get(f"{(a, b)[k % 2].url}/v1/algorithms", headers=alice).status_code
             for k in range(7)]
    assert codes == [200] * 6 + [429]
    # Four failed key checks from this address, spread over both replicas, spend the one
    # budget: the fifth gets no check on either.
    wrong = {"Authorization": "Bearer not-a-key"}
    codes = [httpx.get(f"{(a, b)[k % 2].url}/v1/jobs", headers=wrong).status_code
             for k in range(5)]
    assert codes == [401] * 4 + [429]
    other = httpx.get(f"{a.url}/v1/jobs", headers=wrong)
    assert other.status_code == 429 and other.json()["code"] == "AUTH_THROTTLED"
    # Alice's key, seen to work from here on both replicas, still does: her reads are
    # spent (her own limit), her submissions are not.
    assert httpx.get(f"{b.url}/v1/jobs", headers=alice).json()["code"] == "RATE_LIMITED"
    job = httpx.post(f"{a.url}/v1/jobs", headers=alice, json={"map": _map(), "settings": {
        "population": 10, "iterations": 10}}, timeout=10)
    assert job.status_code == 202


def test_a_killed_api_replica_loses_no_job(redis_client):
    d = deploy(apis=2, nodes=1)
    try:
        a, b = d.apis
        job = submit(a.url, {**MEDIUM, "iterations": 1500})
        a.process.kill()
        a.process.wait()
        done = wait_status(b.url, job["id"], ("succeeded", "failed"), timeout=60)
        assert done["status"] == "succeeded"
        assert httpx.post(f"{b.url}/v1/plan", json={"map": _map(), "settings": MEDIUM},
                          timeout=30).status_code == 200
    finally:
        undeploy(d, redis_client)


@pytest.mark.deployment(apis=1, nodes=2, PLANNER_JOBS__MAX_ATTEMPTS="2")
def test_a_killed_worker_node_s_job_is_taken_over_by_another(own, redis_client):
    (api,) = own.apis
    # Long enough (several seconds) to be killed while it runs, short enough to run twice
    # within the test's minute.
    job = submit(api.url, {**LONG, "iterations": 4000})
    wait_status(api.url, job["id"], ("running",))
    victim = own.node_running(redis_client)
    t0 = time.monotonic()
    victim.process.send_signal(signal.SIGKILL)
    done = wait_status(api.url, job["id"], ("succeeded", "failed"), timeout=60)
    assert done["status"] == "succeeded", done["error"]
    events = read_events(api.url, job["id"])
    retries = [e.json() for e in events if e.event == "retry"]
    assert retries and retries[0]["attempt"] == 2
    assert time.monotonic() - t0 < 60
    assert [int(e.id) for e in events] == list(range(1, len(events) + 1))


@pytest.mark.deployment(apis=1, nodes=2)
def test_a_killed_worker_node_s_job_fails_with_worker_died_within_15_s(own, redis_client):
    (api,) = own.apis
    job = submit(api.url, LONG)
    wait_status(api.url, job["id"], ("running",))
    victim = own.node_running(redis_client)
    t0 = time.monotonic()
    victim.process.send_signal(signal.SIGKILL)
    failed = wait_status(api.url, job["id"], ("failed", "succeeded"), timeout=15)
    assert time.monotonic() - t0 < 15
    assert failed["status"] == "failed" and failed["error"]["code"] == "WORKER_DIED"


@pytest.mark.deployment(apis=1, nodes=1)
def test_a_killed_worker_process_fails_its_job_and_is_replaced(own):
    (api,) = own.apis
    (node,) = own.nodes
    victim = submit(api.url, LONG)
    wait_status(api.url, victim["id"], ("running",))
    (pid,) = node.worker_pids()
    os.kill(pid, signal.SIGKILL)
    failed = wait_status(api.url, victim["id"], ("failed",), timeout=15)
    assert failed["error"]["code"] == "WORKER_DIED"
    after = submit(api.url, MEDIUM)
    assert wait_status(api.url, after["id"], ("succeeded",), timeout=60)["result"]["feasible"]


@pytest.mark.deployment(apis=1, nodes=1)
def test_a_worker_node_hands_back_its_job_on_sigterm(own):
    (api,) = own.apis
    (node,) = own.nodes
    job = submit(api.url, LONG)
    wait_status(api.url, job["id"], ("running",))
    t0 = time.monotonic()
    node.process.send_signal(signal.SIGTERM)
    assert node.process.wait(timeout=15) == 0
    assert time.monotonic() - t0 < 3 + 3  # the grace, and then some
    assert httpx.get(f"{api.url}/v1/jobs/{job['id']}").json()["status"] == "queued"
    own.add_node()
    wait_status(api.url, job["id"], ("running",), timeout=60)
    httpx.delete(f"{api.url}/v1/jobs/{job['id']}", timeout=10)


@pytest.mark.deployment(apis=1, nodes=2, PLANNER_ACCESS__API_KEYS=API_KEYS,
                        PLANNER_JOBS__MAX_QUEUE="16", PLANNER_JOBS__QUEUE_SHARE="1")
def test_one_client_s_flood_does_not_delay_another_s_job_on_any_node(own):
    (api,) = own.apis
    # A twentieth of LONG_JOB (a second or so): much longer than posting eight, which is
    # what lets both nodes be busy with Alice's when Bob's comes.
    body = {"map": _map(), "settings": {"population": LONG_JOB["population"] // 4,
                                        "iterations": LONG_JOB["iterations"] // 5,
                                        "stall_iterations": 0}}

    def post(name: str, seed: int) -> str:
        r = httpx.post(f"{api.url}/v1/jobs", timeout=10,
                       headers={"Authorization": f"Bearer {KEYS[name]}"},
                       json={**body, "settings": {**body["settings"], "seed": seed}})
        assert r.status_code == 202, r.text
        return r.json()["id"]

    theirs = [post("alice", seed) for seed in range(8)]
    mine = post("bob", 0)
    started = {}
    deadline = time.monotonic() + 120
    for name, job_id in [("bob", mine)] + [("alice", j) for j in theirs]:
        while (job := httpx.get(f"{api.url}/v1/jobs/{job_id}", timeout=5, headers={
                "Authorization": f"Bearer {KEYS[name]}"}).json())["status"] in (
                "queued", "running"):
            assert time.monotonic() < deadline
            time.sleep(0.1)
        assert job["status"] == "succeeded", job
        started[job_id] = datetime.fromisoformat(job["started_at"])
    before = sorted(started[j] for j in theirs if started[j] < started[mine])
    # Both nodes ran one of Alice's when Bob's came; the next free one takes Bob's, as
    # Alice runs more (one more may have started first in a race). First in, first out,
    # all eight went first.
    assert len(before) <= 3, (before, started[mine])


def test_a_redis_outage_gives_503s_and_recovery_without_a_restart(redis_client, tmp_path):
    port = free_port()
    server = _redis_server(port, tmp_path)
    prefix = fresh_prefix()
    env = {"PLANNER_REDIS_URL": f"redis://127.0.0.1:{port}/0",
           "PLANNER_SHARED__REDIS_PREFIX": prefix, "PLANNER_SHARED__REDIS_TIMEOUT_S": "1", **FAST}
    d = Deployment(prefix, env)
    try:
        d.add_node()
        d.apis.append(start_server(PLANNER_WORKERS="0", **env))
        d.wait_workers(1)
        (api,) = d.apis
        assert _plan(api.url).status_code == 200
        server.terminate()
        server.wait()
        t0 = time.monotonic()
        while httpx.get(f"{api.url}/readyz", timeout=10).status_code != 503:
            assert time.monotonic() - t0 < 5
            time.sleep(0.1)
        for method, path in (("POST", "/v1/jobs"), ("POST", "/v1/plan"),
                             ("GET", "/v1/jobs"), ("GET", "/v1/jobs/x")):
            r = httpx.request(method, f"{api.url}{path}", timeout=10,
                              json={"map": _map(), "settings": MEDIUM})
            assert r.status_code == 503, (path, r.text)
            assert r.json()["code"] == "STORE_UNAVAILABLE" and int(r.headers["retry-after"]) >= 1
        assert httpx.get(f"{api.url}/healthz").status_code == 200
        server = _redis_server(port, tmp_path)
        d.wait_workers(1, timeout=30)
        assert _plan(api.url).status_code == 200
    finally:
        undeploy(d, None)
        server.terminate()
        server.wait()


def _redis_server(port: int, where) -> subprocess.Popen:
    server = subprocess.Popen(["redis-server", "--port", str(port), "--bind", "127.0.0.1",
                               "--save", "", "--appendonly", "no", "--dir", str(where)],
                              stdout=subprocess.DEVNULL)
    import redis  # the test skipped already if the extra were missing

    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            redis.Redis(port=port, socket_timeout=1).ping()
            return server
        except redis.RedisError:
            time.sleep(0.05)
    server.kill()
    raise TimeoutError("redis-server did not start")


def _map() -> dict:
    return field_map(CASE1_OBSTACLES)


def _plan(url: str) -> httpx.Response:
    return httpx.post(f"{url}/v1/plan", json={"map": _map(), "settings": MEDIUM}, timeout=30)
