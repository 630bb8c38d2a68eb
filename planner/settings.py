"""The algorithm settings of one plan, each with its default (the contract's AlgorithmSettings)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True)
class PlanSettings:
    """Algorithm settings; every field has a default (the contract's AlgorithmSettings)."""

    algorithm: str = "gwo-woa"
    search: str = "auto"
    population: int = 50
    iterations: int = 200
    nodes: int | str = "auto"
    seed: int | None = None
    seeding: str = "route"
    seed_fraction: float = 0.2
    reference_max_obstacles: int = 1000
    samples_per_segment: int = 20
    init: str | None = None
    tent_q: float = 0.7
    penalty: str = "graded"
    penalty_weight: float = 100.0
    smoothness_weight: float = 0.0
    safety_weight: float = 0.0
    safety_margin: float = 0.0
    time_limit_s: float | None = None
    # The run ends once a feasible best has improved by at most stall_tolerance of itself
    # over the last stall_iterations iterations (0: every iteration runs).
    stall_iterations: int = 30
    stall_tolerance: float = 1e-5

    def __post_init__(self) -> None:
        choices = {"search": ("auto", "1d", "2d", "route"), "penalty": ("graded", "flat"),
                   "seeding": ("route", "none"), "init": (None, "uniform", "tent")}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, not {getattr(self, name)!r}")
        if self.nodes != "auto" and not (isinstance(self.nodes, int) and self.nodes >= 1):
            raise ValueError(f"nodes must be 'auto' or a positive integer, not {self.nodes!r}")
        if self.population < 2 or self.iterations < 1 or self.samples_per_segment < 2:
            raise ValueError("population >= 2, iterations >= 1, samples_per_segment >= 2")
        if (not isinstance(self.stall_iterations, int) or self.stall_iterations < 0
                or not self.stall_tolerance >= 0.0):
            raise ValueError("stall_iterations >= 0, stall_tolerance >= 0")

    @classmethod
    def from_dict(cls, data: dict) -> PlanSettings:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown settings {sorted(unknown)}")
        return cls(**data)

    @property
    def chooses_nodes(self) -> bool:
        """Whether the planner picks the node count from the map (``nodes="auto"``)."""
        return self.nodes == "auto"

    @property
    def warm_count(self) -> int:
        """The wolves that start at (or around) the route."""
        return max(1, round(self.seed_fraction * self.population))
