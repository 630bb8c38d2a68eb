"""Real service processes on loopback ports for tests and benchmarks."""

from __future__ import annotations

import asyncio
import os
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from typing import IO

import httpx


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def worker_pids_of(pid: int) -> list[int]:
    """A process's worker processes (spawned interpreters, not the resource tracker)."""
    pids = []
    for entry in os.listdir("/proc"):
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmdline = f.read()
        except (OSError, ValueError, IndexError):
            continue
        if ppid == pid and b"spawn_main" in cmdline:
            pids.append(int(entry))
    return pids


@dataclass
class LiveServer:
    process: subprocess.Popen
    url: str

    def worker_pids(self) -> list[int]:
        return worker_pids_of(self.process.pid)


@dataclass
class LiveNode:
    """A worker node (``python -m service.worker``): no HTTP, only the shared queue."""

    process: subprocess.Popen

    def worker_pids(self) -> list[int]:
        return worker_pids_of(self.process.pid)


def start_node(**env: str) -> LiveNode:
    environ = {**os.environ, "PLANNER_LOG_LEVEL": "warning", **env}
    return LiveNode(subprocess.Popen([sys.executable, "-m", "service.worker"], env=environ))


def start_server(output: IO | None = None, **env: str) -> LiveServer:
    """A service process on a free loopback port; its log goes to ``output`` if given."""
    port = free_port()
    environ = {**os.environ, "PLANNER_HOST": "127.0.0.1", "PLANNER_PORT": str(port),
               "PLANNER_LOG_LEVEL": "warning", **env}
    process = subprocess.Popen([sys.executable, "-m", "service"], env=environ, stdout=output,
                               stderr=output)
    url = f"http://127.0.0.1:{port}"
    wait_until_ready(url, process)
    return LiveServer(process, url)


def wait_until_ready(url: str, process: subprocess.Popen, timeout: float = 60) -> None:
    """Wait for the service process at ``url`` to answer /readyz with 200; kill it and
    raise if it exits or does not get ready within ``timeout``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                return
        except httpx.TransportError:
            pass
        if process.poll() is not None:
            raise RuntimeError(f"server exited with {process.returncode}")
        time.sleep(0.1)
    process.kill()
    raise TimeoutError("live server never became ready")


def stop_server(server: LiveServer | LiveNode) -> None:
    if server.process.poll() is None:
        server.process.terminate()
        try:
            server.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            server.process.kill()
            server.process.wait()


def wait_workers(url: str, count: int, timeout: float = 60) -> None:
    """Wait until the service at ``url`` reports at least ``count`` ready workers."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        r = httpx.get(f"{url}/readyz", timeout=5)
        if r.status_code == 200 and r.json()["workers"] >= count:
            return
        time.sleep(0.1)
    raise TimeoutError(f"fewer than {count} workers came up")


async def plans_per_second(url: str, body: dict, jobs: int) -> float:
    """Throughput of ``jobs`` identical POST /v1/plan requests sent at once."""
    async with httpx.AsyncClient(base_url=url, timeout=120) as c:
        t0 = time.perf_counter()
        results = await asyncio.gather(*(c.post("/v1/plan", json=body) for _ in range(jobs)))
        elapsed = time.perf_counter() - t0
    assert all(r.status_code == 200 for r in results), [r.text for r in results][:1]
    return jobs / elapsed
