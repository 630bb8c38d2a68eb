"""API keys: 401s with a stable code, open paths, key lists and files, the start refusal off
loopback, and keys that never reach a log line."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import AsyncIterator

import httpx
import pytest

from service.app import StartupRefused, create_app
from service.auth import KeyConfigError, exposure_error, is_loopback, load_keys, parse_key_file
from service.settings import ServiceSettings
from tests.servers import free_port
from tests.service.conftest import wait_ready

pytestmark = pytest.mark.anyio
ALICE, BOB = "alice-key-0123456789abcdef", "bob-key-fedcba9876543210"


@pytest.fixture(scope="module")
async def keyed(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    # These tests send dozens of wrong keys from one address on purpose: a budget above
    # that, so they see 401s (the throttle past it: test_auth_throttle.py).
    app = create_app(ServiceSettings(workers=1, access={"api_keys": f"alice:{ALICE}, bob:{BOB}",
                                                        "auth_failure_budget": 1000}))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            await wait_ready(c)
            yield c


def auth(key: str) -> dict:
    return {"Authorization": f"Bearer {key}"}


@pytest.mark.parametrize("headers", [{}, auth("not-a-key-of-anyone-here"),
                                     {"Authorization": f"Basic {ALICE}"},
                                     auth(ALICE[:-1]), auth(ALICE + "x"),
                                     {"Authorization": b"Bearer " + "é".encode() * 20}])
async def test_a_missing_or_wrong_key_gets_401_problem(keyed, headers):
    for method, path in (("GET", "/v1/jobs"), ("GET", "/v1/algorithms"),
                         ("DELETE", "/v1/jobs/abc"), ("GET", "/v1/jobs/abc/events")):
        r = await keyed.request(method, path, headers=headers)
        assert r.status_code == 401, (method, path, r.text)
        assert r.headers["content-type"] == "application/problem+json"
        assert r.headers["www-authenticate"].startswith("Bearer")
        assert r.json()["code"] == "UNAUTHORIZED"
    # A body is not even read without a key.
    r = await keyed.post("/v1/plan", content=b"{", headers=headers)
    assert r.status_code == 401


async def test_a_right_key_is_served_as_its_client(keyed, caplog):
    caplog.set_level("INFO", logger="service.http")
    for key, name in ((ALICE, "alice"), (BOB, "bob")):
        r = await keyed.get("/v1/algorithms", headers=auth(key))
        assert r.status_code == 200
        line = [rec for rec in caplog.records if rec.name == "service.http"][-1]
        assert line.client == name and line.status == 200


async def test_probes_and_docs_are_open_metrics_are_not(keyed):
    for path in ("/healthz", "/readyz", "/docs", "/openapi.json"):
        assert (await keyed.get(path)).status_code == 200, path
    assert (await keyed.get("/metrics")).status_code == 401
    assert (await keyed.get("/metrics", headers=auth(BOB))).status_code == 200
    spec = (await keyed.get("/openapi.json")).json()
    assert spec["components"]["securitySchemes"]["bearer"]["scheme"] == "bearer"
    assert spec["paths"]["/v1/plan"]["post"]["security"] == [{"bearer": []}]


async def test_settings_choose_which_operator_paths_need_a_key(anyio_backend):
    app = create_app(ServiceSettings(workers=1, access={"api_keys": f"alice:{ALICE}",
                                                        "open_docs": False, "open_metrics": True}))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            assert (await c.get("/docs")).status_code == 401
            assert (await c.get("/openapi.json")).status_code == 401
            assert (await c.get("/metrics")).status_code == 200
            assert (await c.get("/healthz")).status_code == 200


def test_key_list_and_key_file_parse_and_name_the_faulty_entry(tmp_path):
    path = tmp_path / "keys"
    path.write_text(f"# fleet keys\n\nalice {ALICE}\n  bob   {BOB}  \n")
    ring = load_keys(ServiceSettings(access={"api_keys": f"carol:{'c' * 16}",
                                             "api_keys_file": str(path)}))
    assert ring.client(ALICE.encode()) == "alice" and ring.client(BOB.encode()) == "bob"
    assert ring.client(b"c" * 16) == "carol" and ring.client(b"c" * 15) is None
    assert ALICE not in repr(ring)
    with pytest.raises(KeyConfigError, match="line 2: expected 'client-name key'") as err:
        parse_key_file(f"alice {ALICE}\nbob {BOB} extra\n", "keys")
    assert BOB not in str(err.value)
    for text, match in (("alice", "expected client-name:key"), ("alice:short", "shorter than 16"),
                        (f":{ALICE}", "expected a client name")):
        with pytest.raises(KeyConfigError, match=match) as err:
            load_keys(ServiceSettings(access={"api_keys": text}))
        assert ALICE not in str(err.value)
    with pytest.raises(KeyConfigError, match="more than one client"):
        load_keys(ServiceSettings(access={"api_keys": f"a:{ALICE},b:{ALICE}"}))
    with pytest.raises(KeyConfigError, match="No such file"):
        load_keys(ServiceSettings(access={"api_keys_file": str(tmp_path / "missing")}))
    assert load_keys(ServiceSettings()) is None


def test_keys_are_needed_off_loopback_unless_anonymous_is_allowed():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.0.0.7")
    assert not is_loopback("planner.example.org")
    ring = load_keys(ServiceSettings(access={"api_keys": f"alice:{ALICE}"}))
    assert exposure_error(ServiceSettings(host="0.0.0.0"), None) is not None
    assert exposure_error(ServiceSettings(host="0.0.0.0"), ring) is None
    assert exposure_error(ServiceSettings(host="0.0.0.0",
                                          access={"allow_anonymous": True}), None) is None
    assert exposure_error(ServiceSettings(host="127.0.0.1"), None) is None
    with pytest.raises(StartupRefused, match="PLANNER_ACCESS__ALLOW_ANONYMOUS"):
        create_app(ServiceSettings(host="0.0.0.0"))


def run_service(**env: str) -> subprocess.CompletedProcess:
    environ = {**os.environ, "PLANNER_PORT": str(free_port()), "PLANNER_WORKERS": "1", **env}
    return subprocess.run([sys.executable, "-m", "service"], env=environ, capture_output=True,
                          text=True, timeout=60)


def test_the_service_refuses_to_start_exposed_without_keys():
    done = run_service(PLANNER_HOST="0.0.0.0")
    assert done.returncode == 2
    assert "refusing to serve without API keys on 0.0.0.0" in done.stderr
    assert "Traceback" not in done.stderr
    done = run_service(PLANNER_HOST="127.0.0.1", PLANNER_ACCESS__API_KEYS="alice:short")
    assert done.returncode == 2 and "shorter than 16" in done.stderr


def test_keys_never_reach_the_log(tmp_path):
    port = free_port()
    out = (tmp_path / "log").open("w+")
    environ = {**os.environ, "PLANNER_HOST": "127.0.0.1", "PLANNER_PORT": str(port),
               "PLANNER_WORKERS": "1", "PLANNER_LOG_LEVEL": "debug",
               "PLANNER_ACCESS__API_KEYS": f"alice:{ALICE}"}
    process = subprocess.Popen([sys.executable, "-m", "service"], env=environ, stdout=out,
                               stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.1)
        assert httpx.get(f"{url}/v1/jobs", headers=auth(ALICE)).status_code == 200
        assert httpx.get(f"{url}/v1/jobs", headers=auth(BOB)).status_code == 401
        assert httpx.post(f"{url}/v1/plan", headers=auth(ALICE), json={}).status_code == 422
    finally:
        process.terminate()
        process.wait(timeout=30)
    out.seek(0)
    log = out.read()
    assert "client=alice" in log and " 401 " in log  # the requests were logged...
    assert ALICE not in log and BOB not in log  # ...without their keys
