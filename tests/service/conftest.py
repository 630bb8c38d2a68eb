"""Service fixtures: the app in-process over httpx with its real process pool."""

from __future__ import annotations

import time
from collections.abc import AsyncIterator

import anyio
import httpx
import pytest

from service.app import create_app
from service.settings import ServiceSettings


@pytest.fixture(scope="session")
def anyio_backend() -> str:
    return "asyncio"


@pytest.fixture(scope="session")
async def client(anyio_backend) -> AsyncIterator[httpx.AsyncClient]:
    """One app with its real process pool for the whole session, driven over ASGI."""
    app = create_app(ServiceSettings(workers=2, max_queue=8, max_body_bytes=200_000,
                                     max_obstacles=500, sync_budget=2_000_000))
    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
            await wait_ready(c)
            yield c


async def wait_ready(c: httpx.AsyncClient, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (await c.get("/readyz")).status_code == 200:
            return
        await anyio.sleep(0.05)
    raise TimeoutError("service never became ready")
