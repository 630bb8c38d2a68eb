"""The app factory: settings, job manager, middleware, error handlers and routes in one place."""

from __future__ import annotations

import asyncio
import contextlib
import os
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from starlette.middleware.cors import CORSMiddleware

from service.auth import (
    Authenticate,
    KeyConfigError,
    exposure_error,
    load_keys,
)
from service.backends import backends, limits
from service.buckets import Policy
from service.docs import mount_docs, service_schema
from service.errors import install_handlers
from service.jobs import JobManager
from service.logs import configure_logging
from service.metrics import ServiceMetrics
from service.middleware import (
    BodyShape,
    ClientGone,
    HeaderLimit,
    JsonBody,
    Methods,
    RateLimit,
    RequestMetrics,
    TrustedHosts,
)
from service.routers import catalog, jobs, operations, plan
from service.settings import ServiceSettings, moved_variables
from service.viewer import router as viewer

# Path prefixes the rate limit leaves alone: probes, the viewer's assets, the docs.
UNLIMITED = ("/healthz", "/readyz", "/static/", "/docs", "/openapi.json")


class StartupRefused(RuntimeError):
    """The settings would expose the service unsafely, or do not parse."""


def create_app(settings: ServiceSettings | None = None) -> FastAPI:
    settings = settings or ServiceSettings()
    try:
        keys = load_keys(settings)
    except KeyConfigError as exc:
        raise StartupRefused(str(exc)) from None
    if reason := exposure_error(settings, keys):
        raise StartupRefused(reason)
    metrics = ServiceMetrics()
    buckets = limits(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        chosen = backends(settings)
        manager = JobManager(settings, metrics, chosen.store, chosen.queue, shared=chosen.shared)
        app.state.manager = manager
        manager.start()
        try:
            yield
        finally:
            try:
                await manager.shutdown()
            finally:
                with contextlib.suppress(TimeoutError, OSError):
                    await asyncio.wait_for(buckets.aclose(), settings.shared.redis_timeout_s)

    app = FastAPI(
        title="GWO-WOA path planner",
        version="0.3.0",
        summary="Smooth collision-free paths for mobile robots among discs, polygons and "
                "occupancy grids",
        lifespan=lifespan,
        # One schema per model: the grid's data is validated from a wider input type, which
        # would otherwise name every model holding a map twice (-Input, -Output).
        separate_input_output_schemas=False,
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.metrics = metrics
    install_handlers(app)
    routers = [module.router for module in (plan, jobs, catalog, operations)] + [viewer]
    for router in routers:
        app.include_router(router)
    mount_docs(app)

    def openapi() -> dict:
        if app.openapi_schema is None:
            app.openapi_schema = service_schema(app, settings, keyed=keys is not None)
        return app.openapi_schema

    app.openapi = openapi
    # Added innermost first: a request meets client-gone, metrics, header size, hosts, CORS,
    # keys, rate, methods, body, routes. The header check is inside metrics, so its 431s are counted
    # and logged like every other answer.
    app.add_middleware(JsonBody, limit=settings.limits.max_body_bytes,
                       timeout_s=settings.http.body_timeout_s,
                       shape=BodyShape(settings.limits.max_obstacles,
                                       settings.limits.max_polygon_vertices,
                                       settings.limits.max_batch_jobs))
    app.add_middleware(Methods, router=app.router,
                       routes=[route for router in routers for route in router.routes])
    if settings.access.rate_limit_per_s > 0:
        reads = settings.access.read_rate_limit_per_s
        app.add_middleware(RateLimit,
                           submit=Policy("submit", settings.access.rate_limit_per_s,
                                         settings.access.rate_limit_burst),
                           read=Policy("read", reads, settings.access.read_rate_limit_burst)
                           if reads > 0 else None,
                           exempt=UNLIMITED, buckets=buckets.rate)
    app.add_middleware(Authenticate, keys=keys, settings=settings, buckets=buckets.auth)
    if origins := settings.access.cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=origins,
                           allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["Authorization", "Content-Type", "Last-Event-ID"])
    if hosts := settings.access.trusted_hosts:
        app.add_middleware(TrustedHosts, hosts=hosts)
    app.add_middleware(HeaderLimit, limit=settings.http.max_header_bytes)
    app.add_middleware(RequestMetrics, metrics=metrics)
    app.add_middleware(ClientGone)
    return app


def main() -> None:
    import uvicorn

    from service.http import guarded_protocol
    from service.server import PlannerServer

    if moved := moved_variables(os.environ):
        # Left as they are, they would be ignored: the service would run on defaults.
        print(f"planner: renamed in 0.3.0: {'; '.join(moved)}", file=sys.stderr)
        sys.exit(2)
    settings = ServiceSettings()
    configure_logging(settings.log_level, settings.log_format)
    try:
        app = create_app(settings)
    except StartupRefused as exc:
        print(f"planner: {exc}", file=sys.stderr)
        sys.exit(2)
    config = uvicorn.Config(app, host=settings.host, port=settings.port, log_config=None,
                            log_level=settings.log_level, access_log=False,
                            timeout_graceful_shutdown=settings.shutdown_grace_s,
                            limit_concurrency=settings.http.limit_concurrency,
                            timeout_keep_alive=settings.http.keep_alive_s,
                            http=guarded_protocol(settings.http.header_timeout_s,
                                                  settings.http.max_header_bytes),
                            # Not uvloop: under it a sync plan's handler never hears that
                            # its client left, and the abandoned plan runs on.
                            loop="asyncio")
    server = PlannerServer(config, app)
    with contextlib.suppress(KeyboardInterrupt):
        server.run()
    if not server.started:
        sys.exit(3)  # uvicorn's code for a failed startup (a port in use, a lifespan error)
