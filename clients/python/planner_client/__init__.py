"""Client for the GWO-WOA path-planning service: HTTP and JSON only, no server code."""

from planner_client.client import AsyncPlannerClient, PlannerClient
from planner_client.errors import PlannerError, StreamError
from planner_client.models import (
    Job,
    JobSummary,
    Map,
    Optimality,
    PathMetrics,
    PlanResult,
    ProgressEvent,
    Scene,
    StreamEvent,
    Timing,
    Violation,
)
from planner_client.rosmap import RosMapError, load_ros_map

__all__ = ["AsyncPlannerClient", "Job", "JobSummary", "Map", "Optimality", "PathMetrics",
           "PlanResult", "PlannerClient", "PlannerError", "ProgressEvent", "RosMapError", "Scene",
           "StreamError", "StreamEvent", "Timing", "Violation", "load_ros_map"]
