"""The container image for real: build it, run the embedded mode, and the shared mode on Redis."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
import yaml

from tests.servers import free_port

ROOT = Path(__file__).resolve().parents[2]
REDIS = ("127.0.0.1", 6379)
# Building the image takes minutes on a fresh machine (more where Docker falls back to vfs
# storage, which copies every layer).
pytestmark = pytest.mark.timeout(1500)
# The image listens on 0.0.0.0, where the service serves only with API keys.
KEY = uuid.uuid4().hex
AUTH = {"Authorization": f"Bearer {KEY}"}
KEYS = ["-e", f"PLANNER_ACCESS__API_KEYS=ci:{KEY}"]
PLAN = {"map": json.loads((ROOT / "planner/experiments/maps/case1.json").read_text()),
        "settings": {"population": 30, "iterations": 40, "seed": 5}}
# Run in the container: a new process plans from the installed package, which its user
# cannot write, loading every compiled kernel from the cache the build filled.
KERNEL_PROBE = """
import json, os, sys
from numba.core.registry import CPUDispatcher
import planner
from planner import plan
from planner.runtime import prepare_process
prepare_process()
result = plan(json.loads(sys.argv[1]), {"population": 10, "iterations": 5, "seed": 3})
kernels = {id(k): k for name, module in list(sys.modules.items())
           if name.startswith("planner") and module is not None
           for k in vars(module).values() if isinstance(k, CPUDispatcher)}.values()
print(json.dumps({"feasible": result.feasible,
                  "writable": os.access(os.path.dirname(planner.__file__), os.W_OK),
                  "hits": sum(sum(k.stats.cache_hits.values()) for k in kernels),
                  "misses": sum(sum(k.stats.cache_misses.values()) for k in kernels)}))
"""


def docker(*args: str, timeout: float = 120, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout,
                          check=check)


def wait_for(what: str, probe: Callable[[], bool], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if probe():
            return
        time.sleep(0.5)
    raise TimeoutError(f"{what}: not within {timeout:g} s")


def answers(url: str) -> bool:
    try:
        return httpx.get(url, timeout=2).status_code == 200
    except httpx.TransportError:
        return False


@pytest.fixture(scope="module")
def image() -> Iterator[str]:
    if shutil.which("docker") is None:
        pytest.skip("no docker client: run .ci/container-base.sh (as .ci/run does)")
    if docker("info", check=False).returncode != 0:
        pytest.skip("no Docker daemon answers: run .ci/container-base.sh (as .ci/run does)")
    tag = f"planner-test:{uuid.uuid4().hex[:10]}"
    before = image_ids()
    try:
        build = docker("build", "--network", "host", "-t", tag, str(ROOT), timeout=1500,
                       check=False)
        assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
        yield tag
    finally:
        # The image and the build stage's layers this run made; older ones are not ours.
        docker("rmi", "-f", tag, check=False)
        ours = sorted(image_ids() - before)
        if ours:
            docker("rmi", "-f", *ours, check=False)


def image_ids() -> set[str]:
    return set(docker("images", "-aq", "--no-trunc").stdout.split())


@pytest.fixture
def run_container(image) -> Iterator[Callable[..., str]]:
    """Start a detached container of the image; every one is removed (logs shown) after."""
    names: list[str] = []

    def run(*options: str, command: tuple[str, ...] = ()) -> str:
        name = f"planner-test-{uuid.uuid4().hex[:10]}"
        docker("run", "-d", "--name", name, *options, image, *command)
        names.append(name)
        return name

    yield run
    for name in names:
        logs = docker("logs", "--tail", "40", name, check=False)
        print(f"--- {name}\n{logs.stdout}{logs.stderr}")
        docker("rm", "-f", name, check=False)


def health(name: str) -> str:
    return docker("inspect", "-f", "{{.State.Health.Status}}", name).stdout.strip()


def test_embedded_mode_serves_plans_as_a_non_root_user_and_turns_healthy(image, run_container):
    port = free_port()
    name = run_container("-p", f"127.0.0.1:{port}:8000", "-e", "PLANNER_WORKERS=1", *KEYS)
    url = f"http://127.0.0.1:{port}"
    wait_for("the container's /readyz", lambda: answers(f"{url}/readyz"), 120)
    assert httpx.get(f"{url}/healthz", timeout=5).json() == {"status": "ok"}
    plan = httpx.post(f"{url}/v1/plan", json=PLAN, headers=AUTH, timeout=60)
    assert plan.status_code == 200, plan.text
    assert plan.json()["feasible"] and plan.json()["seed"] == 5
    # The viewer's files are package data: the installed wheel must carry them.
    page = httpx.get(url, timeout=5)
    assert page.status_code == 200 and 'id="best-path"' in page.text
    assert httpx.get(f"{url}/static/js/main.js", timeout=5).status_code == 200
    assert docker("inspect", "-f", "{{.Config.User}}", image).stdout.strip() == "planner"
    status = docker("exec", name, "cat", "/proc/1/status").stdout
    uid = next(line.split()[1] for line in status.splitlines() if line.startswith("Uid:"))
    assert uid == "10001", "the service (pid 1) does not run as the unprivileged user"
    assert docker("exec", name, "id", "-u").stdout.strip() == "10001"
    # Compiling instead of loading takes minutes: time enough to fail on the count.
    probe = docker("exec", name, "python", "-c", KERNEL_PROBE, json.dumps(PLAN["map"]),
                   timeout=600)
    kernels = json.loads(probe.stdout)
    assert kernels["feasible"] and not kernels["writable"]
    assert kernels["misses"] == 0 and kernels["hits"] >= 20, kernels
    wait_for("the HEALTHCHECK", lambda: health(name) == "healthy", 120)


def redis_answers() -> bool:
    try:
        with socket.create_connection(REDIS, timeout=2) as s:
            s.sendall(b"PING\r\n")
            return s.recv(16).startswith(b"+PONG")
    except OSError:
        return False


def compose_service(name: str) -> dict:
    return yaml.safe_load((ROOT / "compose.yaml").read_text())["services"][name]


def test_shared_mode_an_api_container_and_a_worker_container_plan_together(run_container):
    if not redis_answers():
        pytest.skip(f"no Redis answers at {REDIS[0]}:{REDIS[1]}")
    prefix = f"planner-test-{uuid.uuid4().hex[:10]}"
    port = free_port()
    # Host networking reaches the host's Redis on loopback; each process binds loopback only.
    common = ["--network", "host", "-e", "PLANNER_REDIS_URL=redis://127.0.0.1:6379/0",
              "-e", f"PLANNER_SHARED__REDIS_PREFIX={prefix}", "-e", "PLANNER_HOST=127.0.0.1", *KEYS]
    api, worker = compose_service("api-1"), compose_service("worker-1")
    api_name = run_container(*common, "-e", f"PLANNER_PORT={port}",
                             "-e", f"PLANNER_WORKERS={api['environment']['PLANNER_WORKERS']}")
    # One worker process: the build machine has two cores.
    run_container(*common, "-e", "PLANNER_WORKERS=1", command=tuple(worker["command"]))
    url = f"http://127.0.0.1:{port}"
    try:
        wait_for("the API replica's /healthz", lambda: answers(f"{url}/healthz"), 120)
        job = None

        def submitted() -> bool:
            nonlocal job
            answer = httpx.post(f"{url}/v1/jobs", json=PLAN, headers=AUTH, timeout=10)
            assert answer.status_code in (202, 503), answer.text
            job = answer.json() if answer.status_code == 202 else None
            return job is not None

        wait_for("a job accepted by the API replica", submitted, 60)

        def done() -> bool:
            nonlocal job
            job = httpx.get(f"{url}/v1/jobs/{job['id']}", headers=AUTH, timeout=10).json()
            return job["status"] in ("succeeded", "failed", "cancelled")

        wait_for("the job planned by the worker container", done, 120)
        assert job["status"] == "succeeded", job
        assert job["result"]["feasible"] and job["result"]["seed"] == 5
    finally:
        # This run's keys only; the image carries redis-py, this test's environment need not.
        docker("exec", api_name, "python", "-c",
               "import redis, sys; r = redis.Redis.from_url('redis://127.0.0.1:6379/0'); "
               "keys = list(r.scan_iter(match=sys.argv[1] + '*')); keys and r.delete(*keys)",
               prefix, check=False)


@pytest.fixture(scope="module")
def redis_image(image) -> Iterator[str]:
    """An image for compose.yaml's Redis: the official one where it is present, else a
    stand-in built here from Debian's Redis (no registry is reachable on the build
    machine)."""
    if docker("image", "inspect", "redis:7", check=False).returncode == 0:
        yield "redis:7"
        return
    tag = f"planner-test-redis:{uuid.uuid4().hex[:10]}"
    here = ROOT / "tests" / "container"
    build = docker("build", "--network", "host", "-t", tag, "-f",
                   str(here / "redis.Dockerfile"), str(here), timeout=900, check=False)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    try:
        yield tag
    finally:
        docker("rmi", "-f", tag, check=False)


def compose_command() -> list[str] | None:
    """Compose v2 (``docker compose``) or v1 (``docker-compose``), whichever is here."""
    if docker("compose", "version", check=False).returncode == 0:
        return ["docker", "compose"]
    return ["docker-compose"] if shutil.which("docker-compose") else None


def test_compose_yaml_brings_up_the_shared_mode_and_serves_a_fleet_s_batch(image, redis_image):
    from planner_client import PlannerClient

    command = compose_command()
    if command is None:
        pytest.skip("no docker compose: install Debian's docker-compose (as .ci/run does)")
    ports = [free_port(), free_port()]
    env = {**{k: v for k, v in os.environ.items() if not k.startswith("PLANNER_")},
           "PLANNER_ACCESS__API_KEYS": f"ci:{KEY}", "PLANNER_IMAGE": image,
           "PLANNER_REDIS_IMAGE": redis_image,
           "PLANNER_API_1_PORT": str(ports[0]), "PLANNER_API_2_PORT": str(ports[1])}
    project = ["-p", f"planner-test-{uuid.uuid4().hex[:10]}", "-f", str(ROOT / "compose.yaml")]

    def compose(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
        return subprocess.run([*command, *project, *args], env=env, capture_output=True,
                              text=True, timeout=timeout, check=False)

    try:
        up = compose("up", "-d", "--no-build")
        assert up.returncode == 0, up.stdout[-3000:] + up.stderr[-3000:]
        first, second = (f"http://127.0.0.1:{p}" for p in ports)

        def ready() -> bool:
            try:
                r = httpx.get(f"{first}/readyz", timeout=2)
            except httpx.TransportError:
                return False
            return r.status_code == 200 and r.json()["workers"] >= 4
        wait_for("both worker nodes, through the first API replica", ready, 180)
        wait_for("the second API replica", lambda: answers(f"{second}/readyz"), 60)
        plans = [{**PLAN, "settings": {**PLAN["settings"], "seed": seed}} for seed in range(60)]
        # One batch through one replica, followed to the ends over the other one's feed.
        with PlannerClient(first, api_key=KEY) as api_1, \
                PlannerClient(second, api_key=KEY) as api_2:
            outcomes = api_1.submit_many(plans, timeout=120)
            ids = [o.id for o in outcomes]
            done = list(api_2.as_completed(ids, timeout=180))
        assert sorted(j.id for j in done) == sorted(ids) and len(set(ids)) == 60
        assert all(j.status == "succeeded" and j.result.feasible for j in done)
        assert sorted(j.result.seed for j in done) == list(range(60))
    finally:
        logs = compose("logs", "--tail", "30")
        print(logs.stdout[-6000:], logs.stderr[-2000:])
        compose("down", "-v", "--timeout", "5")
