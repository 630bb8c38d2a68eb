"""Service fixtures: the app in-process over httpx with its real process pool."""

from __future__ import annotations

import time
from collections.abc import AsyncIterator, Callable

import anyio
import httpx
import pytest
from starlette.types import ASGIApp

from service.app import create_app
from service.settings import ServiceSettings
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip

TEST_LIMITS = {"workers": 2, "jobs": {"max_queue": 8, "queue_share": 1.0},
               "limits": {"max_body_bytes": 200_000, "max_obstacles": 500,
                          "sync_budget": 2_000_000}}


def limited_settings(**fields: object) -> ServiceSettings:
    """TEST_LIMITS with ``fields`` over them; a group's fields replace its own one by one
    (``limits={"max_batch_jobs": 3}`` keeps the other test limits)."""
    merged = dict(TEST_LIMITS)
    for name, value in fields.items():
        base = merged.get(name)
        merged[name] = {**base, **value} if isinstance(base, dict) else value
    return ServiceSettings(**merged)


@pytest.fixture(scope="session")
def anyio_backend() -> str:
    return "asyncio"


# Two clients with real API keys, for tests of per-client isolation and fairness.
KEYS = {"alice": "alice-key-0123456789abcdef", "bob": "bob-key-0123456789abcdef0"}
API_KEYS = ",".join(f"{name}:{key}" for name, key in KEYS.items())


def keyed_client(app: ASGIApp, name: str | None) -> httpx.AsyncClient:
    """A client of ``app`` that sends ``name``'s key (no key at all for None)."""
    headers = {"Authorization": f"Bearer {KEYS[name]}"} if name else {}
    return httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://planner",
                             headers=headers)


@pytest.fixture(scope="session")
async def service_app(anyio_backend) -> AsyncIterator[ASGIApp]:
    """One app with its real process pool for the whole session."""
    app = create_app(limited_settings())
    async with app.router.lifespan_context(app):
        yield app


@pytest.fixture(scope="session")
async def client(service_app) -> AsyncIterator[httpx.AsyncClient]:
    """The session's app driven over ASGI, as the anonymous client."""
    transport = httpx.ASGITransport(app=service_app)
    async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
        # Every worker, so that a test may count on the pool's size from its first request.
        await wait_ready(c, workers=TEST_LIMITS["workers"])
        yield c


@pytest.fixture(scope="session")
async def keyed_app(anyio_backend) -> AsyncIterator[ASGIApp]:
    """An app that authenticates alice and bob by their keys, with one worker."""
    app = create_app(limited_settings(workers=1, access={"api_keys": API_KEYS}))
    async with app.router.lifespan_context(app):
        yield app


@pytest.fixture
async def client_as(keyed_app) -> AsyncIterator[Callable[[str | None], httpx.AsyncClient]]:
    """Clients of the keyed app under a name (None: no key)."""
    opened: list[httpx.AsyncClient] = []

    def make(name: str | None) -> httpx.AsyncClient:
        opened.append(keyed_client(keyed_app, name))
        return opened[-1]

    yield make
    for c in opened:
        await c.aclose()


@pytest.fixture(scope="session")
async def shared_client(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    """An app in shared mode on the real Redis (its own key prefix), with two workers."""
    sync = redis_or_skip()
    prefix = fresh_prefix()
    app = create_app(limited_settings(redis_url=REDIS_URL,
                                      shared={"redis_prefix": prefix, "heartbeat_s": 0.2}))
    try:
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
                await wait_ready(c)
                yield c
    finally:
        delete_prefix(sync, prefix)
        sync.close()


async def wait_ready(c: httpx.AsyncClient, timeout: float = 60.0,
                     workers: int | None = None) -> None:
    """Until /readyz answers 200 (from the first worker ready), and reports at least
    ``workers`` workers if given."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        r = await c.get("/readyz")
        if r.status_code == 200 and (workers is None or r.json()["workers"] >= workers):
            return
        await anyio.sleep(0.05)
    raise TimeoutError("service never became ready" if workers is None
                       else f"service never had {workers} workers ready")


def problem_of(r: httpx.Response, status: int, code: str) -> dict:
    """The problem+json body of ``r``, checked to be ``status`` with ``code``."""
    assert r.status_code == status, r.text[:500]
    assert r.headers["content-type"] == "application/problem+json"
    body = r.json()
    assert body["code"] == code, body
    return body
