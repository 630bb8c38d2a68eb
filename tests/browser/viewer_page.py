"""The viewer's page as the browser tests drive it, and what they read off it."""

from __future__ import annotations

from pathlib import Path

import httpx

from tests.servers import LiveServer

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SHOTS = Path(__file__).resolve().parents[2] / "out" / "browser"
RUN_TIMEOUT_MS = 90_000

# Records every value #best-path's points held before it was replaced, from page load on,
# so a test can tell progress drawn during the run from the final result.
RECORDER = """
window.__replaced = [];
document.addEventListener("DOMContentLoaded", () => {
  const path = document.getElementById("best-path");
  new MutationObserver((records) => {
    for (const r of records) window.__replaced.push(r.oldValue || "");
  }).observe(path, {attributes: true, attributeFilter: ["points"], attributeOldValue: true});
});
"""


class Page:
    """A fresh browser profile's page, and the console errors it logged."""

    def __init__(self, context, server: LiveServer) -> None:
        self.context = context
        self.url = server.url
        self.page = context.pages[0] if context.pages else context.new_page()
        self.errors: list[str] = []
        self.page.on("console", lambda m: m.type == "error" and self.errors.append(m.text))
        self.page.on("pageerror", lambda e: self.errors.append(f"uncaught: {e}"))
        self.page.add_init_script(RECORDER)

    def open(self, query: str = "") -> None:
        self.page.goto(f"{self.url}/{query}")
        # The form is built from the catalog once it has arrived.
        self.page.wait_for_selector("#setting-population", state="attached", timeout=30_000)

    def status(self, text: str) -> None:
        from playwright.sync_api import expect

        expect(self.page.locator("#status")).to_have_text(text, timeout=RUN_TIMEOUT_MS)

    def points(self) -> list[tuple[float, float]]:
        return parse_points(self.page.get_attribute("#best-path", "points"))

    def job_id(self) -> str:
        return self.page.evaluate("new URLSearchParams(location.search).get('job')")

    def shot(self, name: str) -> Path:
        SHOTS.mkdir(parents=True, exist_ok=True)
        path = SHOTS / f"{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        return path

    def screen_point(self, x: float, y: float) -> tuple[float, float]:
        """Where the world point (x, y) of the map is on the screen."""
        return tuple(self.page.evaluate(
            """([x, y]) => {
                 const p = new DOMPoint(x, y).matrixTransform(
                   document.getElementById("world").getScreenCTM());
                 return [p.x, p.y];
               }""", [x, y]))


def parse_points(text: str | None) -> list[tuple[float, float]]:
    return [tuple(float(v) for v in pair.split(",")) for pair in (text or "").split()]


def job(server: LiveServer, job_id: str) -> dict:
    return httpx.get(f"{server.url}/v1/jobs/{job_id}", timeout=10).json()
