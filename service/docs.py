"""API docs that work offline (Swagger UI vendored in static/swagger) and the
OpenAPI schema as this service is configured: its limits, its errors, its keys."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.openapi.docs import get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.openapi.utils import get_openapi
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

from service.auth import open_path
from service.settings import ServiceSettings

ASSETS = "/docs/assets"
SWAGGER_DIR = Path(__file__).parent / "static" / "swagger"
PROBLEM_REF = {"$ref": "#/components/schemas/ProblemDetails"}
# Answers of the HTTP edge, before a route runs, by what the operation takes.
EDGE_ANSWERS = {"401": "no valid API key",
                "429": "rate limit, queue share or failed-key budget exceeded"}
BODY_ANSWERS = {"400": "body is not strict JSON", "408": "body not sent in time",
                "413": "body too large", "415": "body is not application/json"}
HEADER_ANSWERS = {"431": "request headers too large"}  # on every path


def docs_router(app: FastAPI) -> APIRouter:
    router = APIRouter(include_in_schema=False)

    @router.get("/docs")
    async def swagger() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url, title=f"{app.title} - docs",
            swagger_js_url=f"{ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS}/favicon-32x32.png",
            oauth2_redirect_url="/docs/oauth2-redirect")

    @router.get("/docs/oauth2-redirect")
    async def redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    return router


def mount_docs(app: FastAPI) -> None:
    app.mount(ASSETS, StaticFiles(directory=SWAGGER_DIR), name="docs-assets")
    app.include_router(docs_router(app))


def _limit(schema: dict, maximum: float) -> None:
    for option in schema.get("anyOf", [schema]):
        if "maximum" in option:
            option["maximum"] = min(option["maximum"], maximum)


def service_schema(app: FastAPI, settings: ServiceSettings, keyed: bool) -> dict:
    """The generated schema with this service's own limits, problem bodies and key."""
    spec = get_openapi(title=app.title, version=app.version, summary=app.summary,
                       routes=app.routes,
                       separate_input_output_schemas=app.separate_input_output_schemas)
    schemas = spec["components"]["schemas"]
    algo = schemas["AlgorithmSettings"]["properties"]
    limits = settings.limits
    for name, limit in (("population", limits.max_population),
                        ("iterations", limits.max_iterations), ("nodes", limits.max_nodes),
                        ("samples_per_segment", limits.max_samples_per_segment)):
        _limit(algo[name], limit)
    schemas["MapModel"]["properties"]["obstacles"]["maxItems"] = limits.max_obstacles
    schemas["PolygonObstacle"]["properties"]["points"]["maxItems"] = limits.max_polygon_vertices
    if keyed:
        spec["components"]["securitySchemes"] = {"bearer": {"type": "http", "scheme": "bearer"}}
    for path, operations in spec["paths"].items():
        for operation in operations.values():
            responses = operation.setdefault("responses", {})
            guarded = not open_path(path, settings)
            edge = {s: d for s, d in EDGE_ANSWERS.items() if guarded and (keyed or s != "401")}
            edge |= HEADER_ANSWERS
            if "requestBody" in operation:
                edge |= BODY_ANSWERS
            for status, description in edge.items():
                responses.setdefault(status, {"description": description})
            for status, response in responses.items():
                if status[0] in "45":
                    response["content"] = {"application/problem+json": {"schema": PROBLEM_REF}}
            if keyed and guarded:
                operation["security"] = [{"bearer": []}]
    return spec
