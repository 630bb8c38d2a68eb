"""The HTTP API, one router per resource: plan, jobs, catalog, operations."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from service.jobs import JobManager
from service.schemas import ProblemDetails

ERRORS = {status: {"model": ProblemDetails, "content": {"application/problem+json": {}}}
          for status in (400, 404, 413, 422, 429, 503)}


async def manager(request: Request) -> JobManager:
    """async although it never waits: FastAPI runs a plain function dependency in a thread."""
    return request.app.state.manager


Manager = Annotated[JobManager, Depends(manager)]
