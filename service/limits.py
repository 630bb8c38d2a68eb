"""Checks of a request against the service's configurable limits and the map's geometry."""

from __future__ import annotations

import numpy as np

from planner import Map, MapError
from planner.encoding import path_samples
from planner.guidance import auto_path_samples
from service.problems import ServiceError
from service.schemas import FieldError, MapModel, PlanRequest
from service.settings import ServiceSettings


def _over(loc: list[str | int], value: int, limit: int, what: str) -> FieldError | None:
    if value <= limit:
        return None
    return FieldError(loc=loc, msg=f"{what} {value} exceeds this service's limit of {limit}",
                      type="limit_exceeded")


def check_request(request: PlanRequest, settings: ServiceSettings) -> None:
    """Raise a 422 naming each limit exceeded, or the map's first geometric fault."""
    s, area = request.settings, request.map
    errors = [e for e in (
        _over(["body", "map", "obstacles"], len(area.obstacles), settings.limits.max_obstacles,
              "obstacle count"),
        _over(["body", "map", "obstacles"], polygon_vertices(area),
              settings.limits.max_polygon_vertices, "polygon vertex count"),
        _over(["body", "map", "grid"], area.grid.width * area.grid.height,
              settings.limits.max_grid_cells, "grid cells") if area.grid else None,
        _over(["body", "settings", "population"], s.population, settings.limits.max_population,
              "population"),
        _over(["body", "settings", "iterations"], s.iterations, settings.limits.max_iterations,
              "iterations"),
        _over(["body", "settings", "nodes"], s.nodes, settings.limits.max_nodes, "nodes")
        if s.nodes != "auto" else None,
        _over(["body", "settings", "samples_per_segment"], s.samples_per_segment,
              settings.limits.max_samples_per_segment, "samples_per_segment"),
    ) if e is not None]
    if not errors:
        per_path = (auto_path_samples(s.samples_per_segment) if s.nodes == "auto"
                    else path_samples(s.nodes, s.samples_per_segment))
        samples = s.population * per_path
        over = _over(["body", "settings"], samples, settings.limits.max_path_samples,
                     "population x spline samples per path")
        errors += [over] if over else []
    if errors:
        raise ServiceError(422, "LIMIT_EXCEEDED", "; ".join(e.msg for e in errors),
                           errors=errors)
    try:
        Map.from_dict(map_dict(area)).validate()
    except MapError as exc:
        loc = ["body", "map", *exc.location]
        raise ServiceError(422, exc.code, exc.message,
                           errors=[FieldError(loc=loc, msg=exc.message, type=exc.code)]) from None


def map_dict(area: MapModel) -> dict:
    """The map as the contract spells it, for the planner: absent bounds and grid stay
    absent, a base64 grid stays a string."""
    return area.model_dump(exclude_none=True)


def polygon_vertices(area: MapModel) -> int:
    return sum(len(p.points) for p in area.polygons)


def boundary_cells(area: MapModel) -> int:
    """Occupied grid cells with a free 4-neighbour (outside the grid is free): the cells
    whose edges the planner traces."""
    if area.grid is None:
        return 0
    occupied = np.pad(area.grid.occupied(), 1)
    inner = occupied[1:-1, 1:-1]
    enclosed = (occupied[:-2, 1:-1] & occupied[2:, 1:-1]
                & occupied[1:-1, :-2] & occupied[1:-1, 2:])
    return int(np.count_nonzero(inner & ~enclosed))


def plan_work(request: PlanRequest) -> int:
    """A plan's size: population x iterations x (discs + polygon vertices + grid boundary
    cells / 16), what its run time grows with."""
    s, area = request.settings, request.map
    # A segment's fitness meets only the traced edges near it, and one edge merges a run of
    # boundary cells: a grid weighs a sixteenth of its boundary.
    parts = len(area.discs) + polygon_vertices(area) + -(-boundary_cells(area) // 16)
    return s.population * s.iterations * max(1, parts)


def check_sync_budget(request: PlanRequest, settings: ServiceSettings) -> int:
    """The plan's work (plan_work), or a 422 if it is past the synchronous budget."""
    cost = plan_work(request)
    if cost > settings.limits.sync_budget:
        raise ServiceError(
            422, "SYNC_BUDGET_EXCEEDED",
            f"population x iterations x (discs + polygon vertices + grid boundary cells / 16) "
            f"= "
            f"{cost:,} exceeds the synchronous budget of {settings.limits.sync_budget:,}; "
            "submit it as a job with POST /v1/jobs",
        )
    return cost
