"""Retry-After under overload: each 429 is promised its own freeing slot, not all the same."""

from __future__ import annotations

import anyio
import httpx
import pytest

from service.app import create_app
from service.settings import ServiceSettings
from tests.maps import CASE1_OBSTACLES, LONG_JOB, field_map
from tests.service.conftest import API_KEYS, keyed_client

pytestmark = pytest.mark.anyio
LONG = {"map": field_map(CASE1_OBSTACLES),
        "settings": {**LONG_JOB, "seed": 1}}


async def both_workers_up(c: httpx.AsyncClient) -> None:
    with anyio.fail_after(60):
        while (await c.get("/readyz")).json().get("workers") != 2:
            await anyio.sleep(0.05)


async def test_successive_429s_are_spread_over_the_slots_as_they_free(anyio_backend):
    app = create_app(ServiceSettings(workers=2, max_queue=6, queue_share=0.34,
                                     api_keys=API_KEYS))
    async with app.router.lifespan_context(app):
        alice, bob = keyed_client(app, "alice"), keyed_client(app, "bob")
        await both_workers_up(alice)
        await app.state.manager.queue.record_duration(10.0)  # jobs here take 10 s
        ids = []
        for who in (alice, bob):
            r = await who.post("/v1/jobs", json=LONG)
            assert r.status_code == 202, r.text
            ids.append((who, r.json()["id"]))
            await anyio.sleep(0.3)  # each reaches a worker
        for who in (alice, alice, bob, bob):  # two queued each: both shares (2 of 6) full
            r = await who.post("/v1/jobs", json=LONG)
            assert r.status_code == 202, r.text
            ids.append((who, r.json()["id"]))
        waits = []
        for _ in range(3):
            r = await alice.post("/v1/jobs", json=LONG)
            assert r.status_code == 429 and r.json()["code"] == "CLIENT_QUEUE_FULL"
            waits.append(int(r.headers["retry-after"]))
        # A slot frees every 10 s / 2 workers; two clients share them fairly: one of
        # Alice's every 10 s, and each retry gets the next one.
        assert waits == [10, 20, 30]
        r = await bob.post("/v1/jobs", json=LONG)
        assert r.status_code == 429 and r.headers["retry-after"] == "10"  # his own line
        for who, job_id in ids:
            await who.delete(f"/v1/jobs/{job_id}")
        await alice.aclose()
        await bob.aclose()
