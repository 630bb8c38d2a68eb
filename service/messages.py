"""What the dispatcher sends a worker process and what the worker sends back: typed messages."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Task:
    """Plan one job: the request's map and settings, as plain dicts."""

    job_id: str
    map: dict
    settings: dict
    progress_interval_s: float
    progress_path: bool
    progress_points: int


@dataclass(frozen=True)
class Stop:
    """Exit once the current job (if any) is over."""


@dataclass(frozen=True)
class Ready:
    """The worker has prepared itself and waits for a task."""


@dataclass(frozen=True)
class ProgressMessage:
    job_id: str
    payload: dict


@dataclass(frozen=True)
class Result:
    """The plan's result, and the progress of its last iteration (sent with it rather than
    before it, so that the service stores both in one step)."""

    job_id: str
    result: dict
    progress: dict | None = None


@dataclass(frozen=True)
class Failure:
    """The planner refused or failed the job; ``code`` is a stable problem code."""

    job_id: str
    code: str
    detail: str


ToWorker = Task | Stop
FromWorker = Ready | ProgressMessage | Result | Failure
