"""The API docs page in a real browser: the vendored Swagger UI renders every operation
from the service's own schema, asking nothing of any other host."""

from __future__ import annotations

from urllib.parse import urlsplit


def test_swagger_ui_renders_the_operations_offline(browser_page, server):
    page = browser_page.context.new_page()  # without the viewer page's recorder script
    hosts, errors = set(), []
    page.on("console", lambda m: m.type == "error" and errors.append(m.text))
    page.on("pageerror", lambda e: errors.append(f"uncaught: {e}"))
    page.on("request", lambda r: hosts.add(urlsplit(r.url).netloc))
    page.goto(f"{server.url}/docs")
    page.wait_for_selector(".opblock", timeout=30_000)
    paths = page.locator(".opblock-summary-path").all_text_contents()
    assert "/v1/plan" in paths and "/v1/jobs/batch" in paths
    assert hosts == {urlsplit(server.url).netloc}
    assert errors == []
