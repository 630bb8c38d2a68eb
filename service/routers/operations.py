"""Operator endpoints: liveness, readiness (workers and the store) and Prometheus metrics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import PlainTextResponse
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from service.routers import ERRORS, Manager

router = APIRouter(tags=["operations"])


@router.get("/healthz")
async def healthz() -> dict:
    return {"status": "ok"}


@router.get("/readyz", responses={503: ERRORS[503]})
async def readyz(jobs: Manager) -> dict:
    return await jobs.readiness()


@router.get("/metrics", response_class=PlainTextResponse)
async def metrics(request: Request, jobs: Manager) -> PlainTextResponse:
    await jobs.refresh_metrics()
    registry = request.app.state.metrics.registry
    return PlainTextResponse(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)
