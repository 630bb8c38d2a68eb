"""Path-planning core: the improved GWO-WOA of the paper, its baselines and the path problem."""

from planner.maps import Map, MapError
from planner.plan import PlanProgress, PlanSettings, plan

__all__ = ["Map", "MapError", "PlanProgress", "PlanSettings", "plan"]
