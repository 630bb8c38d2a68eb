"""Against a real uvicorn on a loopback port: SSE streams, resumption, faults, shutdown."""

from __future__ import annotations

import os
import signal
import time

import httpx
import pytest
from httpx_sse import connect_sse

from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.servers import start_server, stop_server

MEDIUM = {"population": 60, "iterations": 400, "seed": 11, "stall_iterations": 0}
LONG = {**LONG_JOB, "seed": 2}


def submit(url: str, settings: dict, **extra) -> dict:
    r = httpx.post(f"{url}/v1/jobs", json={"map": field_map(CASE1_OBSTACLES),
                                          "settings": settings, **extra}, timeout=10)
    assert r.status_code == 202, r.text
    return r.json()


def read_events(url: str, job_id: str, last_event_id: int | None = None,
                stop_after: int | None = None) -> list:
    headers = {} if last_event_id is None else {"Last-Event-ID": str(last_event_id)}
    events = []
    with httpx.Client(timeout=30) as c, connect_sse(c, "GET", f"{url}/v1/jobs/{job_id}/events",
                                                     headers=headers) as source:
        assert source.response.headers["content-type"].startswith("text/event-stream")
        for sse in source.iter_sse():
            events.append(sse)
            if stop_after is not None and len(events) >= stop_after:
                break
    return events


def wait_status(url: str, job_id: str, statuses: tuple[str, ...], timeout: float = 30) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        job = httpx.get(f"{url}/v1/jobs/{job_id}", timeout=5).json()
        if job["status"] in statuses:
            return job
        time.sleep(0.05)
    raise TimeoutError(f"job {job_id} still {job['status']}")


def test_job_streams_progress_then_one_result(live):
    job = submit(live.url, MEDIUM, progress_path=True)
    events = read_events(live.url, job["id"])
    kinds = [e.event for e in events]
    assert kinds[-1] == "result" and set(kinds[:-1]) == {"progress"}
    ids = [int(e.id) for e in events]
    assert ids == list(range(1, len(ids) + 1))
    progress = [e.json() for e in events[:-1]]
    assert progress[0]["iteration"] == 1 and progress[-1]["iteration"] == MEDIUM["iterations"]
    assert len(progress) < MEDIUM["iterations"]  # throttled
    best = [p["best_fitness"] for p in progress]
    assert best == sorted(best, reverse=True)
    assert progress[-1]["path"][0] == [20, 80]
    result = events[-1].json()
    assert result["fitness"] == pytest.approx(progress[-1]["best_fitness"])
    # A subscriber after the end gets the whole history again.
    late = read_events(live.url, job["id"])
    assert [(e.id, e.event, e.data) for e in late] == [(e.id, e.event, e.data) for e in events]


def test_resume_with_last_event_id_gets_the_rest_once(live):
    job = submit(live.url, {**MEDIUM, "iterations": 3000})
    first = read_events(live.url, job["id"], stop_after=3)
    rest = read_events(live.url, job["id"], last_event_id=int(first[-1].id))
    ids = [int(e.id) for e in first + rest]
    assert ids == list(range(1, len(ids) + 1))
    assert rest[-1].event == "result"


def test_cancel_a_running_job_within_an_iteration(live):
    job = submit(live.url, LONG)
    wait_status(live.url, job["id"], ("running",))
    t0 = time.monotonic()
    r = httpx.delete(f"{live.url}/v1/jobs/{job['id']}", timeout=10).json()
    assert r["status"] == "cancelled" and time.monotonic() - t0 < 2
    assert r["error"]["code"] == "CANCELLED" and r["result"]["cut_short"] == "stopped"
    events = read_events(live.url, job["id"])
    assert events[-1].event == "error" and events[-1].json()["code"] == "CANCELLED"


def test_time_limit_ends_with_the_best_so_far(live):
    job = submit(live.url, {**LONG, "time_limit_s": 0.5})
    done = wait_status(live.url, job["id"], ("succeeded", "failed"))
    assert done["status"] == "succeeded"
    assert done["result"]["cut_short"] == "time_limit"
    assert done["result"]["iterations"] < LONG["iterations"]
    assert done["result"]["feasible"]


def test_disconnecting_does_not_cancel(live):
    job = submit(live.url, {**MEDIUM, "iterations": 1500})
    read_events(live.url, job["id"], stop_after=1)
    assert wait_status(live.url, job["id"], ("succeeded", "cancelled"))["status"] == "succeeded"


def test_a_killed_worker_fails_only_its_job_and_is_replaced(lone_server):
    url = lone_server.url
    victim = submit(url, LONG)
    waiting = submit(url, MEDIUM)
    wait_status(url, victim["id"], ("running",))
    (pid,) = lone_server.worker_pids()
    os.kill(pid, signal.SIGKILL)
    failed = wait_status(url, victim["id"], ("failed",))
    assert failed["error"]["code"] == "WORKER_DIED"
    assert "exited" in failed["error"]["detail"]
    assert wait_status(url, waiting["id"], ("succeeded",), timeout=60)["result"]["feasible"]
    assert httpx.get(f"{url}/readyz").status_code == 200
    assert lone_server.worker_pids() and lone_server.worker_pids() != [pid]


def test_shutdown_stops_running_jobs_and_leaves_no_orphans(lone_server):
    submit(lone_server.url, LONG)
    time.sleep(0.5)
    workers = lone_server.worker_pids()
    assert workers
    t0 = time.monotonic()
    lone_server.process.send_signal(signal.SIGTERM)
    # uvicorn re-raises the signal after a graceful shutdown, hence -SIGTERM.
    assert lone_server.process.wait(timeout=20) in (0, -signal.SIGTERM)
    assert time.monotonic() - t0 < 3 + 5  # the grace period, and then some
    time.sleep(0.2)
    for pid in workers:
        assert not os.path.exists(f"/proc/{pid}") or _zombie(pid)


def _zombie(pid: int) -> bool:
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split()[2] == "Z"


def test_clients_that_leave_a_stream_leave_no_error_in_the_log(tmp_path):
    # FastAPI's SSE keep-alive raised on about one disconnect in three (logged as an
    # unhandled error with a traceback); twenty disconnects made that near certain.
    log_path = tmp_path / "server.log"
    with log_path.open("w") as output:
        server = start_server(output=output)
        try:
            job = submit(server.url, LONG)
            for _ in range(20):
                assert len(read_events(server.url, job["id"], stop_after=1)) == 1
            assert httpx.delete(f"{server.url}/v1/jobs/{job['id']}").status_code == 200
        finally:
            stop_server(server)
    log = log_path.read_text()
    assert "Traceback" not in log and "unhandled error" not in log, log[:2000]
