"""Service fixtures: the app in-process over httpx with its real process pool."""

from __future__ import annotations

import time
from collections.abc import AsyncIterator, Callable

import anyio
import httpx
import pytest
from starlette.types import ASGIApp, Receive, Scope, Send

from service.app import create_app
from service.settings import ServiceSettings
from tests.redis_help import REDIS_URL, delete_prefix, fresh_prefix, redis_or_skip

TEST_LIMITS = {"workers": 2, "max_queue": 8, "max_body_bytes": 200_000, "max_obstacles": 500,
               "sync_budget": 2_000_000, "queue_share": 1.0}


@pytest.fixture(scope="session")
def anyio_backend() -> str:
    return "asyncio"


def as_client(app: ASGIApp, name: str) -> ASGIApp:
    """The app as seen by client ``name``: what authentication would put in the scope."""

    async def wrapped(scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            scope = {**scope, "state": {**scope.get("state", {}), "client": name}}
        await app(scope, receive, send)

    return wrapped


@pytest.fixture(scope="session")
async def service_app(anyio_backend) -> AsyncIterator[ASGIApp]:
    """One app with its real process pool for the whole session."""
    app = create_app(ServiceSettings(**TEST_LIMITS))
    async with app.router.lifespan_context(app):
        yield app


@pytest.fixture(scope="session")
async def client(service_app) -> AsyncIterator[httpx.AsyncClient]:
    """The session's app driven over ASGI, as the anonymous client."""
    transport = httpx.ASGITransport(app=service_app)
    async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
        await wait_ready(c)
        yield c


@pytest.fixture
async def client_as(service_app) -> AsyncIterator[Callable[[str], httpx.AsyncClient]]:
    """Clients of the session's app under other names."""
    opened: list[httpx.AsyncClient] = []

    def make(name: str) -> httpx.AsyncClient:
        c = httpx.AsyncClient(transport=httpx.ASGITransport(app=as_client(service_app, name)),
                              base_url="http://planner")
        opened.append(c)
        return c

    yield make
    for c in opened:
        await c.aclose()


@pytest.fixture(scope="session")
async def shared_client(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    """An app in shared mode on the real Redis (its own key prefix), with two workers."""
    sync = redis_or_skip()
    prefix = fresh_prefix()
    app = create_app(ServiceSettings(**TEST_LIMITS, redis_url=REDIS_URL, redis_prefix=prefix,
                                     heartbeat_s=0.2))
    try:
        async with app.router.lifespan_context(app):
            transport = httpx.ASGITransport(app=app)
            async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
                await wait_ready(c)
                yield c
    finally:
        delete_prefix(sync, prefix)
        sync.close()


async def wait_ready(c: httpx.AsyncClient, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (await c.get("/readyz")).status_code == 200:
            return
        await anyio.sleep(0.05)
    raise TimeoutError("service never became ready")
