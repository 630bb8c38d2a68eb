"""The service's JSON contract as pydantic models: requests, results, jobs, problems."""

from __future__ import annotations

import base64
import binascii
from datetime import datetime
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    StrictBool,
    StrictInt,
    Tag,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

# A request's numbers: "1.5" is an error, not 1.5 (an int is still a number), and a count
# is an integer, not 80.0.
Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]
MapPoint = tuple[Number, Number]
Algorithm = Literal["gwo-woa", "gwo", "woa", "pso"]
Search = Literal["auto", "1d", "2d", "route"]
JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Bounds(Strict):
    x_min: Number
    x_max: Number
    y_min: Number
    y_max: Number


class Obstacle(Strict):
    """A disc."""

    type: Literal["circle"] = "circle"
    x: Number
    y: Number
    r: Number = Field(gt=0, description="radius; the robot radius is added to it")


class PolygonObstacle(Strict):
    """A simple polygon: either orientation, convex or not (the planner checks that it is
    simple and has an area)."""

    type: Literal["polygon"]
    points: list[MapPoint] = Field(min_length=3, description="its vertices, [x, y] each")


def _obstacle_kind(value: Any) -> str | None:
    kind = value.get("type", "circle") if isinstance(value, dict) else getattr(value, "type", None)
    return kind if kind in ("circle", "polygon") else None


# Chosen by "type" (absent: a disc) rather than tried in turn, so that an error names the
# field of the obstacle that was meant; errors.py drops the tag from the location.
AnyObstacle = Annotated[
    Annotated[Obstacle, Tag("circle")] | Annotated[PolygonObstacle, Tag("polygon")],
    Discriminator(_obstacle_kind, custom_error_type="obstacle_type",
                  custom_error_message='an obstacle is a disc {"x", "y", "r"} or '
                  '{"type": "polygon", "points": [[x, y], ...]}')]
OBSTACLE_TAGS = ("circle", "polygon")
GRID_MIN, GRID_MAX = -1, 100
GridValue = Annotated[int, Field(ge=GRID_MIN, le=GRID_MAX)]


def _grid_error(message: str) -> PydanticCustomError:
    return PydanticCustomError("invalid_grid", message)


def grid_values(data: list[int] | str) -> np.ndarray:
    """The cells of a grid's ``data`` (a list of ints or base64 of signed bytes), flat."""
    if isinstance(data, str):
        try:
            raw = base64.b64decode(data, validate=True)
        except (binascii.Error, ValueError):
            raise _grid_error("data is neither a list of ints nor valid base64") from None
        return np.frombuffer(raw, np.int8)
    if not isinstance(data, list):
        raise _grid_error("data must be a list of ints or a base64 string")
    if not set(map(type, data)) <= {int}:  # bool is not int here, nor is 1.0
        i = next(i for i, v in enumerate(data) if type(v) is not int)
        raise _grid_error(f"data[{i}] is {str(data[i])[:20]!r}, not an integer")
    try:
        return np.array(data, np.int64)
    except OverflowError:
        i = next(i for i, v in enumerate(data) if not GRID_MIN <= v <= GRID_MAX)
        raise _grid_error(f"data[{i}] lies outside {GRID_MIN}..{GRID_MAX}") from None


class Grid(Strict):
    """An occupancy grid in ROS nav_msgs/OccupancyGrid conventions."""

    resolution: Number = Field(gt=0, description="metres (map units) per cell")
    origin: MapPoint = Field(description="world position of the lower-left corner of cell (0, 0)")
    width: StrictInt = Field(ge=1, description="cells per row")
    height: StrictInt = Field(ge=1, description="rows")
    data: list[int] | str = Field(
        description="width x height cells, row-major, row 0 the bottom row (lowest y): "
        "-1 unknown, 0..100 occupancy; a list of ints or base64 of signed bytes")
    # 65 as ROS map_saver writes it: a cell at 65 or more is occupied.
    occupied_thresh: StrictInt = Field(65, ge=0, le=100,
                                       description="a cell with a value >= this is occupied")
    unknown: Literal["occupied", "free"] = Field("occupied", description="how -1 cells count")

    @field_validator("data", mode="plain", json_schema_input_type=list[GridValue] | str)
    @classmethod
    def _cells(cls, data: Any, info: ValidationInfo) -> list[int] | str:
        # Checked here with numpy: a million cells as pydantic items would take a second
        # and list a million errors.
        values = grid_values(data)
        width, height = info.data.get("width"), info.data.get("height")
        if width is not None and height is not None and values.size != width * height:
            raise _grid_error(f"data holds {values.size:,} cells; width x height is "
                              f"{width * height:,}")
        bad = (values < GRID_MIN) | (values > GRID_MAX)
        if bad.any():
            i = int(np.argmax(bad))
            raise _grid_error(f"data[{i}] = {int(values[i])} lies outside {GRID_MIN}..{GRID_MAX}")
        return data

    def occupied(self) -> np.ndarray:
        """The occupied cells as a (height, width) bool array, row 0 the bottom row."""
        values = grid_values(self.data).reshape(self.height, self.width)
        return (values >= self.occupied_thresh) | ((values < 0) & (self.unknown == "occupied"))


class _Omitted:
    """Stands for bounds left out of a map without a grid, so that the error names them."""


class MapModel(Strict):
    bounds: Bounds | None = Field(
        None, description="may be omitted when a grid is given: then the grid's extent")
    start: MapPoint
    goal: MapPoint
    obstacles: list[AnyObstacle] = []
    robot_radius: Number = Field(0.0, ge=0)
    grid: Grid | None = None
    start_heading: Number | None = Field(
        None, description="radians, counter-clockwise from +x (read modulo 2 pi): the path "
        "leaves the start along it; absent or null: free")
    goal_heading: Number | None = Field(
        None, description="radians, counter-clockwise from +x (read modulo 2 pi): the path "
        "arrives at the goal along it; absent or null: free")
    min_turning_radius: Number = Field(
        0.0, ge=0, description="map units; the path's curvature stays within 1 / this "
        "(forward driving); 0: the robot turns on the spot")

    @model_validator(mode="before")
    @classmethod
    def _bounds_or_grid(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("bounds") is None and data.get("grid") is None:
            return {**data, "bounds": _Omitted()}
        return data

    @field_validator("bounds", mode="before")
    @classmethod
    def _required_without_grid(cls, bounds: Any) -> Any:
        if isinstance(bounds, _Omitted):
            raise PydanticCustomError("missing", "Field required: a map without a grid needs "
                                      "bounds")
        return bounds

    @property
    def discs(self) -> list[Obstacle]:
        return [o for o in self.obstacles if isinstance(o, Obstacle)]

    @property
    def polygons(self) -> list[PolygonObstacle]:
        return [o for o in self.obstacles if isinstance(o, PolygonObstacle)]


class AlgorithmSettings(Strict):
    """Hard bounds live here; the service's configurable limits are checked on top."""

    population: StrictInt = Field(50, ge=2, le=100_000, description="search agents")
    iterations: StrictInt = Field(200, ge=1, le=1_000_000)
    nodes: Annotated[StrictInt, Field(ge=1, le=1_000)] | Literal["auto"] = Field(
        "auto", description="free mid-points of the spline; auto: chosen from the map")
    seed: StrictInt | None = Field(None, ge=0, lt=2**63, description="omit for a random seed")
    seeding: Literal["route", "none"] = Field(
        "route", description="seed part of the population along the exact shortest route")
    seed_fraction: Number = Field(0.2, ge=0, le=1)
    reference_max_obstacles: StrictInt = Field(
        1000, ge=0, le=1_000, description="most circles (discs and polygon or cell corners) "
        "the exact shortest-path yardstick may use")
    samples_per_segment: StrictInt = Field(20, ge=2, le=10_000)
    init: Literal["uniform", "tent"] | None = Field(
        None, description="initial population; default: tent for gwo-woa, else uniform"
    )
    tent_q: Number = Field(0.7, gt=0, lt=1)
    penalty: Literal["graded", "flat"] = "graded"
    penalty_weight: Number = Field(100.0, ge=0, le=1e6)
    smoothness_weight: Number = Field(0.0, ge=0, le=1e6)
    safety_weight: Number = Field(0.0, ge=0, le=1e6)
    safety_margin: Number = Field(0.0, ge=0)
    time_limit_s: Number | None = Field(None, gt=0, description="ends with the best so far")
    stall_iterations: StrictInt = Field(
        30, ge=0, le=1_000_000, description="end once a feasible best has improved by at most "
        "stall_tolerance of itself over this many iterations; 0: run every iteration")
    stall_tolerance: Number = Field(1e-5, ge=0, le=1)


class PlanRequest(Strict):
    map: MapModel
    algorithm: Algorithm = "gwo-woa"
    search: Search = Field("auto", description="auto: route when the exact shortest route is known")
    settings: AlgorithmSettings = AlgorithmSettings()
    progress_path: StrictBool = Field(False, description="include the best path in progress events")


class PathMetrics(BaseModel):
    min_clearance: float | None = Field(description="to the nearest inflated obstacle rim")
    max_curvature: float = Field(description="largest Menger curvature of the returned "
                                 "polyline (1/map units)")
    bending_energy: float = Field(description="integral of squared curvature")
    curvature_bound: float | None = Field(
        description="1 / min_turning_radius, which max_curvature must not exceed (relative "
        "tolerance 1e-3); null without a turning radius")


Constraint = Literal["collision", "bounds", "curvature", "start_heading", "goal_heading"]


class Violation(BaseModel):
    """A constraint the returned path breaks, and by how much."""

    constraint: Constraint
    amount: float = Field(
        description="collision: deepest entry into an inflated obstacle, bounds: farthest "
        "outside the bounds (map units); curvature: max_curvature - curvature_bound "
        "(1/map units); start_heading, goal_heading: angle between the first or last "
        "segment and the heading (radians)")
    detail: str = Field(description="the violation in words")


class Optimality(BaseModel):
    status: Literal["exact", "lower_bound", "skipped", "no_path"] = Field(
        description="exact: the optimum is known (the shortest route, or a collision-free "
        "Dubins path); lower_bound: only a lower bound is; skipped: not computed; no_path: "
        "no collision-free path exists")
    detail: str | None
    shortest_length: float | None = Field(
        description="exact shortest collision-free length, headings and turning radius "
        "ignored")
    dubins_length: float | None = Field(
        description="obstacle-free Dubins length between the poses with min_turning_radius "
        "(pose to point when one heading is given); null without a radius or a heading")
    lower_bound: float | None = Field(
        description="the larger of shortest_length and dubins_length; null if neither")
    length_ratio: float | None = Field(description="length / lower_bound")
    path: list[tuple[float, float]] | None = Field(
        None, description="the exact shortest route's polyline; null when none is known")


class Scene(BaseModel):
    """What the map's obstacles became for the planner."""

    discs: int
    polygons: int
    grid_cells: int = Field(description="occupied cells")
    edges: int = Field(description="after tracing the grid and merging collinear cell edges")
    vertices: int
    covered_discs: int = Field(
        0, description="discs left out because no path can meet them: each lies inside "
        "another disc, or its whole rim (inflated) inside other discs or beyond the bounds")
    simplified: bool = Field(description="a conservative simplification beyond that was applied")
    detail: str | None = Field(description="what the simplification did")


class Timing(BaseModel):
    total_s: float
    optimize_s: float
    queued_s: float


class PlanResult(BaseModel):
    feasible: bool = Field(description="collision-free, inside the bounds, within the "
                           "curvature bound and along the headings")
    violations: list[Violation] = Field(
        description="what makes the path infeasible; empty when feasible is true")
    path: list[tuple[float, float]]
    headings: list[float]
    waypoints: list[tuple[float, float]]
    length: float
    fitness: float
    metrics: PathMetrics
    convergence: list[float]
    timing: Timing
    optimality: Optimality
    scene: Scene
    algorithm: Algorithm
    search: Literal["1d", "2d", "route"]
    seed: int
    nodes: int
    iterations: int
    evaluations: int
    cut_short: Literal["stopped", "time_limit"] | None


class ProgressEvent(BaseModel):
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


class ProblemDetails(BaseModel):
    """RFC 9457 problem details with a stable ``code`` to branch on."""

    type: str = "about:blank"
    title: str
    status: int
    detail: str
    code: str
    errors: list[FieldError] | None = None
    retry_after: float | None = Field(
        None, description="on a refusal a retry may overcome (429, 503): the seconds until "
        "it may, to the millisecond (the Retry-After header counts whole seconds)")


class Job(BaseModel):
    id: str
    status: JobStatus
    request: PlanRequest = Field(description="what the job was asked to plan")
    algorithm: Algorithm
    search: Search
    created_at: datetime
    started_at: datetime | None = None
    finished_at: datetime | None = None
    progress: ProgressEvent | None = None
    result: PlanResult | None = None
    error: ProblemDetails | None = None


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


class JobEnded(BaseModel):
    """A ``GET /v1/events`` event (``ended``): one of the caller's jobs has ended."""

    id: str
    status: JobStatus
    feasible: bool | None = Field(None, description="the result's, if it has one")
    length: float | None = None
    error_code: str | None = None


class JobList(BaseModel):
    jobs: list[JobSummary]
    next_before: float | None = Field(
        None, description="pass as ?before= for the next page (older jobs); null at the end")


class BatchRequest(Strict):
    """Plans to queue in one request, each validated and queued on its own."""

    jobs: list[Any] = Field(
        min_length=1, description="each a POST /v1/jobs body (PlanRequest)",
        json_schema_extra={"items": {"$ref": "#/components/schemas/PlanRequest"}})


class BatchItem(BaseModel):
    """One request of a batch: its queued job, or what POST /v1/jobs would have answered
    instead (and, for a queue's 429, the seconds until a slot is likely to free, to the
    millisecond: a Retry-After header would round them up to whole seconds)."""

    job: JobSummary | None = None
    problem: ProblemDetails | None = None
    retry_after: float | None = None


class BatchAnswer(BaseModel):
    jobs: list[BatchItem] = Field(description="one per request, in the request's order")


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
