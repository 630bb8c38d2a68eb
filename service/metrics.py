"""Prometheus metrics on a registry of the app's own (no process-wide globals)."""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram


class ServiceMetrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter("planner_http_requests", "HTTP requests by route and status",
                                ["method", "route", "status"], registry=self.registry)
        self.jobs = Counter("planner_jobs", "Finished jobs by status", ["status"],
                            registry=self.registry)
        self.job_duration = Histogram(
            "planner_job_duration_seconds", "Time from start to end of a job's planning",
            buckets=(0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60, 300, 600),
            registry=self.registry)
        self.queue_depth = Gauge("planner_queue_depth",
                                 "Jobs waiting for a worker (the deployment's, in shared mode)",
                                 registry=self.registry)
        self.busy_workers = Gauge("planner_busy_workers", "Workers running a job",
                                  registry=self.registry)
        self.workers = Gauge("planner_workers",
                             "Live worker processes (of every live node, in shared mode)",
                             registry=self.registry)
        self.worker_deaths = Counter("planner_worker_deaths",
                                     "Worker processes that died unexpectedly",
                                     registry=self.registry)
