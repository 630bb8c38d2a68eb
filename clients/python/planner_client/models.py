"""Typed views of the service's JSON, with the server's field names."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

FINISHED = ("succeeded", "failed", "cancelled")  # the statuses a job ends in


def _pick(cls, data: dict) -> dict:
    names = {f.name for f in fields(cls)}
    return {k: v for k, v in data.items() if k in names}


@dataclass(frozen=True)
class Map:
    """A map as the service reads it (``MapModel``); obstacles, bounds and the grid stay
    plain dicts in the contract's JSON shape."""

    start: tuple[float, float]
    goal: tuple[float, float]
    bounds: dict | None = None
    obstacles: list[dict] = field(default_factory=list)
    robot_radius: float = 0.0
    grid: dict | None = None
    start_heading: float | None = None  # radians, counter-clockwise from +x; None: free
    goal_heading: float | None = None
    min_turning_radius: float = 0.0  # map units; 0: turns on the spot

    def to_dict(self) -> dict:
        """The map's JSON, leaving out what is absent (a missing grid, a free heading)."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["start"], data["goal"] = list(self.start), list(self.goal)
        return {k: v for k, v in data.items() if v is not None}

    @classmethod
    def from_dict(cls, data: dict) -> Map:
        values = _pick(cls, data)
        values["start"], values["goal"] = tuple(data["start"]), tuple(data["goal"])
        return cls(**values)


@dataclass(frozen=True)
class PathMetrics:
    min_clearance: float | None
    max_curvature: float
    bending_energy: float
    curvature_bound: float | None = None  # 1 / min_turning_radius; None without a radius


@dataclass(frozen=True)
class Violation:
    """A constraint the path breaks (collision, bounds, curvature, start_heading,
    goal_heading) and by how much."""

    constraint: str
    amount: float
    detail: str


@dataclass(frozen=True)
class Timing:
    total_s: float
    optimize_s: float
    queued_s: float


@dataclass(frozen=True)
class Optimality:
    status: str
    detail: str | None
    shortest_length: float | None
    length_ratio: float | None  # length / lower_bound
    path: list[tuple[float, float]] | None = None
    dubins_length: float | None = None
    lower_bound: float | None = None  # the larger of shortest_length and dubins_length


@dataclass(frozen=True)
class Scene:
    """What the map's obstacles became for the planner."""

    discs: int
    polygons: int
    grid_cells: int
    edges: int
    vertices: int
    simplified: bool
    detail: str | None = None
    covered_discs: int = 0  # discs no path can meet, left out


@dataclass(frozen=True)
class PlanResult:
    feasible: bool
    path: list[tuple[float, float]]
    headings: list[float]
    waypoints: list[tuple[float, float]]
    length: float
    fitness: float
    metrics: PathMetrics
    convergence: list[float]
    timing: Timing
    optimality: Optimality
    algorithm: str
    search: str
    seed: int
    nodes: int
    iterations: int
    evaluations: int
    cut_short: str | None = None
    scene: Scene | None = None  # None from a server older than polygon and grid maps
    violations: list[Violation] = field(default_factory=list)  # empty when feasible
    raw: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def from_dict(cls, data: dict) -> PlanResult:
        values = _pick(cls, data)
        values["path"] = [tuple(p) for p in data["path"]]
        values["waypoints"] = [tuple(p) for p in data["waypoints"]]
        values["metrics"] = PathMetrics(**_pick(PathMetrics, data["metrics"]))
        values["timing"] = Timing(**_pick(Timing, data["timing"]))
        optimality = _pick(Optimality, data["optimality"])
        if optimality.get("path") is not None:
            optimality["path"] = [tuple(p) for p in optimality["path"]]
        values["optimality"] = Optimality(**optimality)
        if data.get("scene") is not None:
            values["scene"] = Scene(**_pick(Scene, data["scene"]))
        values["violations"] = [Violation(**_pick(Violation, v))
                                for v in data.get("violations") or []]
        return cls(**values, raw=data)


@dataclass(frozen=True)
class ProgressEvent:
    iteration: int
    iterations: int
    best_fitness: float
    best_length: float
    feasible: bool
    path: list[tuple[float, float]] | None = None

    @classmethod
    def from_dict(cls, data: dict) -> ProgressEvent:
        values = _pick(cls, data)
        if data.get("path") is not None:
            values["path"] = [tuple(p) for p in data["path"]]
        return cls(**values)


@dataclass(frozen=True)
class Job:
    id: str
    status: str
    algorithm: str
    search: str
    created_at: str
    started_at: str | None = None
    finished_at: str | None = None
    progress: ProgressEvent | None = None
    result: PlanResult | None = None
    error: dict | None = None
    request: dict | None = None  # what the job was asked to plan, as sent

    @property
    def finished(self) -> bool:
        return self.status in FINISHED

    @classmethod
    def from_dict(cls, data: dict) -> Job:
        values = _pick(cls, data)
        if data.get("progress"):
            values["progress"] = ProgressEvent.from_dict(data["progress"])
        if data.get("result"):
            values["result"] = PlanResult.from_dict(data["result"])
        return cls(**values)


@dataclass(frozen=True)
class JobSummary:
    """A job as ``GET /v1/jobs`` lists it: its state, without the request and the result."""

    id: str
    status: str
    algorithm: str
    search: str
    created_at: str
    started_at: str | None = None
    finished_at: str | None = None
    iteration: int | None = None
    best_length: float | None = None
    feasible: bool | None = None
    error_code: str | None = None

    @property
    def finished(self) -> bool:
        return self.status in FINISHED

    @classmethod
    def from_dict(cls, data: dict) -> JobSummary:
        return cls(**_pick(cls, data))


@dataclass(frozen=True)
class StreamEvent:
    """One Server-Sent Event of a job: ``progress``, then ``result`` or ``error``."""

    id: int
    event: str
    data: Any

    @property
    def final(self) -> bool:
        return self.event in ("result", "error")

    @property
    def progress(self) -> ProgressEvent | None:
        return ProgressEvent.from_dict(self.data) if self.event == "progress" else None

    @property
    def result(self) -> PlanResult | None:
        return PlanResult.from_dict(self.data) if self.event == "result" else None
