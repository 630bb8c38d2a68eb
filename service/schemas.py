"""The service's JSON contract as pydantic models: requests, results, jobs, problems."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

Finite = Annotated[float, Field(allow_inf_nan=False)]
Point = tuple[Finite, Finite]
Algorithm = Literal["gwo-woa", "gwo", "woa", "pso"]
Search = Literal["auto", "1d", "2d", "route"]
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Bounds(Strict):
    x_min: Finite
    x_max: Finite
    y_min: Finite
    y_max: Finite


class Obstacle(Strict):
    x: Finite
    y: Finite
    r: Finite = Field(gt=0, description="radius; the robot radius is added to it")


class MapModel(Strict):
    bounds: Bounds
    start: Point
    goal: Point
    obstacles: list[Obstacle] = []
    robot_radius: Finite = Field(0.0, ge=0)


class AlgorithmSettings(Strict):
    """Hard bounds live here; the service's configurable limits are checked on top."""

    population: int = Field(50, ge=2, le=100_000, description="search agents")
    iterations: int = Field(200, ge=1, le=1_000_000)
    nodes: Annotated[int, Field(ge=1, le=1_000)] | Literal["auto"] = Field(
        "auto", description="free mid-points of the spline; auto: chosen from the map")
    seed: int | None = Field(None, ge=0, lt=2**63, description="omit for a random seed")
    seeding: Literal["route", "none"] = Field(
        "route", description="seed part of the population along the exact shortest route")
    seed_fraction: Finite = Field(0.2, ge=0, le=1)
    reference_max_obstacles: int = Field(
        400, ge=0, le=1_000, description="largest map for the exact shortest-path yardstick")
    samples_per_segment: int = Field(20, ge=2, le=10_000)
    init: Literal["uniform", "tent"] | None = Field(
        None, description="initial population; default: tent for gwo-woa, else uniform"
    )
    tent_q: Finite = Field(0.7, gt=0, lt=1)
    penalty: Literal["graded", "flat"] = "graded"
    penalty_weight: Finite = Field(100.0, ge=0, le=1e6)
    smoothness_weight: Finite = Field(0.0, ge=0, le=1e6)
    safety_weight: Finite = Field(0.0, ge=0, le=1e6)
    safety_margin: Finite = Field(0.0, ge=0)
    time_limit_s: Finite | None = Field(None, gt=0, description="ends with the best so far")


class PlanRequest(Strict):
    map: MapModel
    algorithm: Algorithm = "gwo-woa"
    search: Search = Field("auto", description="auto: route when the exact shortest route is known")
    settings: AlgorithmSettings = AlgorithmSettings()
    progress_path: bool = Field(False, description="include the best path in progress events")


class Metrics(BaseModel):
    min_clearance: float | None = Field(description="to the nearest inflated obstacle rim")
    max_curvature: float
    bending_energy: float = Field(description="integral of squared curvature")


class Optimality(BaseModel):
    status: Literal["exact", "skipped", "no_path"]
    detail: str | None
    shortest_length: float | None = Field(description="exact shortest collision-free length")
    length_ratio: float | None = Field(description="length / shortest_length")
    path: list[tuple[float, float]] | None = Field(
        None, description="the exact shortest route's polyline; null when none is known")


class Timing(BaseModel):
    total_s: float
    optimize_s: float
    queued_s: float


class PlanResult(BaseModel):
    feasible: bool
    path: list[tuple[float, float]]
    headings: list[float]
    waypoints: list[tuple[float, float]]
    length: float
    fitness: float
    metrics: Metrics
    convergence: list[float]
    timing: Timing
    optimality: Optimality
    algorithm: Algorithm
    search: Literal["1d", "2d", "route"]
    seed: int
    nodes: int
    iterations: int
    evaluations: int
    cut_short: Literal["stopped", "time_limit"] | None


class Progress(BaseModel):
    iteration: int
    iterations: int
    best_fitness: float
    best_length: float
    feasible: bool
    path: list[tuple[float, float]] | None = None


class FieldError(BaseModel):
    loc: list[str | int]
    msg: str
    type: str


class Problem(BaseModel):
    """RFC 9457 problem details with a stable ``code`` to branch on."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    code: str
    errors: list[FieldError] | None = None


class Job(BaseModel):
    id: str
    status: JobStatus
    request: PlanRequest = Field(description="what the job was asked to plan")
    algorithm: Algorithm
    search: Search
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    progress: Progress | None = None
    result: PlanResult | None = None
    error: Problem | None = None


class JobSummary(BaseModel):
    """A job in a listing: its state without the request and the result's arrays."""

    id: str
    status: JobStatus
    algorithm: Algorithm
    search: Search
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    iteration: int | None = Field(None, description="latest progress")
    best_length: float | None = None
    feasible: bool | None = Field(None, description="the result's, once there is one")
    error_code: str | None = None


class JobList(BaseModel):
    jobs: list[JobSummary]
    next_before: float | None = Field(
        None, description="pass as ?before= for the next page (older jobs); null at the end")


class SettingInfo(BaseModel):
    name: str
    default: object
    minimum: float | None = None
    maximum: float | None = None
    choices: list[str] | None = None
    description: str | None = None


class Catalog(BaseModel):
    algorithms: list[str]
    searches: list[str]
    settings: list[SettingInfo]
    limits: dict[str, float]
