"""Checks of a request against the service's configurable limits and the map's geometry."""

from __future__ import annotations

from planner import Map, MapError
from planner.encoding import path_samples
from planner.guidance import auto_path_samples
from service.errors import ServiceError
from service.schemas import FieldError, PlanRequest
from service.settings import ServiceSettings


def _over(loc: list[str | int], value: int, limit: int, what: str) -> FieldError | None:
    if value <= limit:
        return None
    return FieldError(loc=loc, msg=f"{what} {value} exceeds this service's limit of {limit}",
                      type="limit_exceeded")


def check_request(request: PlanRequest, settings: ServiceSettings) -> None:
    """Raise a 422 naming each limit exceeded, or the map's first geometric fault."""
    s = request.settings
    errors = [e for e in (
        _over(["body", "map", "obstacles"], len(request.map.obstacles), settings.max_obstacles,
              "obstacle count"),
        _over(["body", "settings", "population"], s.population, settings.max_population,
              "population"),
        _over(["body", "settings", "iterations"], s.iterations, settings.max_iterations,
              "iterations"),
        _over(["body", "settings", "nodes"], s.nodes, settings.max_nodes, "nodes")
        if s.nodes != "auto" else None,
        _over(["body", "settings", "samples_per_segment"], s.samples_per_segment,
              settings.max_samples_per_segment, "samples_per_segment"),
    ) if e is not None]
    if not errors:
        per_path = (auto_path_samples(s.samples_per_segment) if s.nodes == "auto"
                    else path_samples(s.nodes, s.samples_per_segment))
        samples = s.population * per_path
        over = _over(["body", "settings"], samples, settings.max_path_samples,
                     "population x spline samples per path")
        errors += [over] if over else []
    if errors:
        raise ServiceError(422, "LIMIT_EXCEEDED", "; ".join(e.msg for e in errors),
                           errors=errors)
    try:
        Map.from_dict(request.map.model_dump()).validate()
    except MapError as exc:
        loc = ["body", "map", *exc.location]
        raise ServiceError(422, exc.code, exc.message,
                           errors=[FieldError(loc=loc, msg=exc.message, type=exc.code)]) from None


def check_sync_budget(request: PlanRequest, settings: ServiceSettings) -> None:
    s = request.settings
    cost = s.population * s.iterations * max(1, len(request.map.obstacles))
    if cost > settings.sync_budget:
        raise ServiceError(
            422, "SYNC_BUDGET_EXCEEDED",
            f"population x iterations x obstacles = {cost:,} exceeds the synchronous budget "
            f"of {settings.sync_budget:,}; submit it as a job with POST /v1/jobs",
        )
