"""The browser tests' fixtures: a live service, Debian's chromium, a fresh profile's page."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.browser.viewer_page import ARGS, CHROMIUM, Page
from tests.servers import LiveServer, start_server, stop_server


@pytest.fixture(scope="module")
def server() -> Iterator[LiveServer]:
    live = start_server(PLANNER_WORKERS="2", PLANNER_EVENTS__PROGRESS_INTERVAL_S="0.02")
    yield live
    stop_server(live)


@pytest.fixture(scope="module")
def playwright():
    if not CHROMIUM.exists():
        pytest.skip(f"no chromium at {CHROMIUM}: install Debian's package "
                    "(apt-get install chromium), as .ci/run does")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        yield p


@pytest.fixture
def browser_page(playwright, server, tmp_path) -> Iterator[Page]:
    context = playwright.chromium.launch_persistent_context(
        str(tmp_path / "profile"), executable_path=str(CHROMIUM), headless=True, args=ARGS,
        viewport={"width": 1280, "height": 800}, accept_downloads=True)
    try:
        yield Page(context, server)
    finally:
        context.close()
