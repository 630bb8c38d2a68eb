"""The viewer's files and example maps as the service serves them (no browser needed)."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from service.app import create_app
from service.schemas import PlanRequest
from service.settings import ServiceSettings
from tests.hard_maps import SUITE
from tests.viewer_maps import VIEWER_MAPS

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "service" / "static" / "examples"


@pytest.fixture
async def client():
    # No lifespan: these routes need no job manager, so no worker processes are started.
    app = create_app(ServiceSettings(workers=1))
    transport = httpx.ASGITransport(app=app)
    async with httpx.AsyncClient(transport=transport, base_url="http://planner") as c:
        yield c


@pytest.fixture
def anyio_backend() -> str:
    return "asyncio"


@pytest.mark.anyio
async def test_the_page_and_its_modules_are_served(client):
    page = await client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    for hook in ('id="best-path"', 'id="status"', 'id="length"', 'id="shortest-path"',
                 'id="start_heading"', 'id="start-heading-arrow"', 'id="curvature-bound"'):
        assert hook in page.text
    for name in ("main", "api", "sse", "scene", "chart", "form", "grid", "polytool"):
        module = await client.get(f"/static/js/{name}.js")
        assert module.status_code == 200
        assert "javascript" in module.headers["content-type"]
    assert (await client.get("/static/nothing.js")).status_code == 404
    assert "/" not in (await client.get("/openapi.json")).json()["paths"]


@pytest.mark.anyio
async def test_the_example_list_is_the_directory(client):
    listed = (await client.get("/static/examples.json")).json()["examples"]
    assert listed == sorted(p.stem for p in EXAMPLES.glob("*.json"))
    assert {"warehouse", "case1", "case2", "polygon-warehouse", "grid-office"} <= set(listed)


def test_every_example_is_a_valid_request():
    for path in EXAMPLES.glob("*.json"):
        PlanRequest.model_validate_json(path.read_text())


def test_examples_are_copies_of_their_sources():
    def shipped(stem: str) -> dict:
        return json.loads((EXAMPLES / f"{stem}.json").read_text())

    client_example = json.loads((ROOT / "clients/python/examples/warehouse.json").read_text())
    assert shipped("warehouse") == client_example
    for case in ("case1", "case2"):
        source = json.loads((ROOT / f"planner/experiments/maps/{case}.json").read_text())
        assert shipped(case) == {"map": source}
    for stem, build in VIEWER_MAPS.items():
        assert shipped(stem) == build(), f"{stem}.json: rerun python -m tests.viewer_maps"
    hard = {name: m for name, m, _ in SUITE}
    exported = [p.stem for p in EXAMPLES.glob("*.json")
                if p.stem not in {"warehouse", "case1", "case2", *VIEWER_MAPS}]
    assert exported
    for stem in exported:
        assert shipped(stem) == {"map": hard[stem]}
