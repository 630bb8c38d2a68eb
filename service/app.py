"""The app factory: settings, job manager, middleware, error handlers and routes in one place."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from service.backends import backends
from service.errors import install_handlers
from service.jobs import JobManager
from service.metrics import Metrics
from service.middleware import BodyLimit, RequestMetrics
from service.routers import catalog, jobs, operations, plan
from service.settings import ServiceSettings


def create_app(settings: ServiceSettings | None = None) -> FastAPI:
    settings = settings or ServiceSettings()
    metrics = Metrics()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        chosen = backends(settings)
        manager = JobManager(settings, metrics, chosen.store, chosen.queue, shared=chosen.shared)
        app.state.manager = manager
        manager.start()
        try:
            yield
        finally:
            await manager.shutdown()

    app = FastAPI(
        title="GWO-WOA path planner",
        version="0.1.0",
        summary="Smooth collision-free paths for mobile robots among circular obstacles",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.metrics = metrics
    install_handlers(app)
    for module in (plan, jobs, catalog, operations):
        app.include_router(module.router)
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    app.add_middleware(RequestMetrics, metrics=metrics)
    return app


def main() -> None:
    import uvicorn

    settings = ServiceSettings()
    logging.basicConfig(level=settings.log_level.upper(),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port,
                log_level=settings.log_level, timeout_graceful_shutdown=settings.shutdown_grace_s)
