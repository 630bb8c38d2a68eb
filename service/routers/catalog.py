"""``GET /v1/algorithms``: what a client may send, with defaults and this service's limits."""

from __future__ import annotations

from typing import get_args

from fastapi import APIRouter

from service.routers import Manager
from service.schemas import Algorithm, AlgorithmSettings, Catalog, Search, SettingInfo

router = APIRouter(tags=["plan"])


@router.get("/v1/algorithms", response_model=Catalog)
async def algorithms(jobs: Manager) -> Catalog:
    """What a client may send: algorithms, searches, settings with defaults and limits."""
    schema = AlgorithmSettings.model_json_schema()["properties"]
    s, j = jobs.settings.limits, jobs.settings.jobs
    # The maximum this service takes: the model's own bound, or the limit under it.
    capped = {"population": s.max_population, "iterations": s.max_iterations,
              "nodes": s.max_nodes, "samples_per_segment": s.max_samples_per_segment}
    infos = []
    for name, field in AlgorithmSettings.model_fields.items():
        prop = schema[name]
        options = prop.get("anyOf", [prop])
        bounds = next((o for o in options if "minimum" in o or "exclusiveMinimum" in o), {})
        choices = [c for o in options for c in o.get("enum", [o["const"]] if "const" in o else [])]
        maximum = bounds.get("maximum", bounds.get("exclusiveMaximum"))
        if name in capped:
            maximum = min(maximum, capped[name])
        infos.append(SettingInfo(
            name=name, default=field.default, description=field.description,
            minimum=bounds.get("minimum", bounds.get("exclusiveMinimum")),
            maximum=maximum, choices=choices or None))
    limits = {"max_obstacles": s.max_obstacles, "max_polygon_vertices": s.max_polygon_vertices,
              "max_grid_cells": s.max_grid_cells, "max_population": s.max_population,
              "max_iterations": s.max_iterations, "max_nodes": s.max_nodes,
              "max_samples_per_segment": s.max_samples_per_segment,
              "max_path_samples": s.max_path_samples,
              "max_body_bytes": s.max_body_bytes, "sync_budget": s.sync_budget,
              "sync_time_limit_s": j.sync_time_limit_s, "max_job_time_s": j.max_job_time_s,
              "max_queue": j.max_queue}
    return Catalog(algorithms=list(get_args(Algorithm)), searches=list(get_args(Search)),
                   settings=infos, limits=limits)
