"""Path-planning core: the improved GWO-WOA of the paper, its baselines and the path problem."""

from planner.maps import Map, MapError
from planner.plan import PlanProgress, plan
from planner.result import Optimality, PlanResult, Timing
from planner.settings import PlanSettings
from planner.verdict import PathMetrics, Violation

__all__ = ["Map", "MapError", "Optimality", "PathMetrics", "PlanProgress", "PlanResult",
           "PlanSettings", "Timing", "Violation", "plan"]
