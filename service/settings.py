"""Service settings: deployment basics at the top, the rest in groups; PLANNER_* variables."""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic.fields import FieldInfo
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

ENV_PREFIX = "PLANNER_"
NESTED = "__"


def usable_cpus() -> int:
    """CPUs this process may run on (a container's cpuset, not the host's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def comma_list(value: object) -> object:
    """A comma-separated string (the form an environment variable can hold) as its items,
    stripped; blank items are dropped, from a list too."""
    if isinstance(value, str):
        value = value.split(",")
    if isinstance(value, list | tuple):
        return [v.strip() if isinstance(v, str) else v for v in value
                if not isinstance(v, str) or v.strip()]
    return value


class Group(BaseModel):
    """A group of settings, one field of ServiceSettings."""

    # A misspelt or misplaced field is an error, not a setting silently left at its default.
    model_config = ConfigDict(extra="forbid")


class LimitSettings(Group):
    """Limits of a request: what one request may ask for."""

    max_obstacles: int = Field(
        10_000, ge=0, description="obstacles in one map, then 422 LIMIT_EXCEEDED")
    max_polygon_vertices: int = Field(100_000, ge=0, description="all polygons' vertices")
    max_grid_cells: int = Field(4_000_000, ge=0, description="width x height of the grid")
    max_population: int = Field(2_000, ge=2, description="search agents of one plan")
    max_iterations: int = Field(10_000, ge=1, description="iterations of one plan")
    max_nodes: int = Field(50, ge=1, description="free spline nodes a request may ask for")
    max_samples_per_segment: int = Field(
        200, ge=2, description="spline samples between two nodes a request may ask for")
    max_path_samples: int = Field(
        500_000, ge=1000, description="agents x spline samples per path: bounds worker memory")
    # A 1000 x 1000 grid is 1.3 MB as base64 and, as a list of ints, 4.0 MB compact and
    # 5.0 MB as json.dumps writes it ("100, " a cell at worst).
    max_body_bytes: int = Field(
        6_000_000, ge=1024, description="request body size, then 413 PAYLOAD_TOO_LARGE")
    max_batch_jobs: int = Field(100, ge=1, description="plans in one POST /v1/jobs/batch")
    sync_budget: int = Field(
        3_000_000, ge=1, description="agents x iterations x max(1, discs + polygon vertices + "
        "grid boundary cells / 16) for /v1/plan")
    max_validation_errors: int = Field(20, ge=1, description="field errors listed in a 422")


class JobSettings(Group):
    """Jobs, queue and retention: how many wait, how long they run and are kept."""

    max_queue: int = Field(64, ge=0, description="queued jobs before 429")
    queue_share: float = Field(
        0.5, gt=0, le=1, description="share of MAX_QUEUE one client's queued jobs may take "
        "while other clients' jobs wait (alone, a client may fill the queue); one share of "
        "slots past MAX_QUEUE (at most MAX_QUEUE) is kept for clients below their share")
    admission_wait_s: float = Field(
        1.0, ge=0.0, le=10.0, description="a POST /v1/jobs that finds the queue full is "
        "held up to this long, queued as soon as a slot frees, when one is likely to free "
        "for it in that time; else 429 at once (0: never held)")
    sync_time_limit_s: float = Field(
        30.0, gt=0, description="time limit of a /v1/plan, counted from arrival, queue "
        "included; then 504 TIMEOUT")
    max_job_time_s: float = Field(600.0, gt=0, description="per-job time limit")
    kill_grace_s: float = Field(5.0, gt=0, description="past a limit or cancel, then kill")
    max_attempts: int = Field(
        1, ge=1, description="runs of a job whose worker died before it fails with WORKER_DIED")
    job_ttl_s: float = Field(3600.0, gt=0, description="how long finished jobs are kept")
    max_jobs_kept: int = Field(
        1_000, ge=1,
        description="finished listed jobs kept (the unlisted jobs of /v1/plan do not count)")
    max_kept_jobs_bytes: int = Field(
        50_000_000, ge=10_000_000,
        description="finished jobs' requests and results the embedded store keeps, as JSON "
        "(held in memory at a few times that); the oldest go first")
    job_json_cache_bytes: int = Field(
        64 * 2**20, ge=0, description="finished jobs' JSON kept encoded for repeated reads "
        "(bytes, per replica)")


class EventSettings(Group):
    """Following jobs: how often progress is told, how much of it is kept, and how many
    follow one job or one client at once."""

    progress_interval_s: float = Field(0.1, ge=0.0, description="progress throttle")
    max_progress_points: int = Field(
        200, ge=2, description="vertices of the path in a progress event, at most")
    max_event_log_bytes: int = Field(
        2_000_000, ge=10_000, description="a job's event log; later progress is not logged")
    max_event_logs_bytes: int = Field(
        200_000_000, ge=100_000,
        description="all event logs of the embedded store together (Redis: its maxmemory)")
    max_feed_events: int = Field(
        10_000, ge=10, description="ended jobs a client's GET /v1/events keeps for resuming")
    max_subscribers_per_job: int = Field(
        32, ge=1, description="open event streams of one job on one replica, then 429")
    max_wait_s: float = Field(
        30.0, gt=0, description="longest long-poll of GET /v1/jobs/{id}?wait=SECONDS")
    max_waits_per_client: int = Field(
        256, ge=0, description="long-polls one client may hold open on one replica; past "
        "them, a ?wait= answers at once, as without it")


class AccessSettings(Group):
    """Keys and access: who may call, how often, from which origins and hosts."""

    # NoDecode: the environment's comma form is split by _lists, not parsed as JSON.
    api_keys: Annotated[list[str], NoDecode] = Field(
        default_factory=list, repr=False,
        description="client-name:key pairs (comma-separated in the environment); "
        "empty: no keys")
    api_keys_file: str | None = Field(None, description="file of 'client-name key' lines")
    allow_anonymous: bool = Field(
        False, description="serve without keys on a non-loopback address (refused otherwise)")
    open_docs: bool = Field(True, description="/docs and /openapi.json need no key")
    open_metrics: bool = Field(False, description="/metrics needs no key")
    auth_failure_budget: int = Field(
        30, ge=1, description="failed key checks an address may make at once, then 429")
    auth_failure_window_s: float = Field(
        60.0, gt=0, description="how long an address takes to earn its whole budget back")
    max_auth_sources: int = Field(
        10_000, ge=1, description="addresses the failed-key throttle remembers at once")
    rate_limit_per_s: float = Field(
        150.0, ge=0, description="requests per second per client (sustained), reads apart; "
        "0: no limit on any request")
    rate_limit_burst: int = Field(300, ge=1, description="requests a client may send at once")
    read_rate_limit_per_s: float = Field(
        500.0, ge=0, description="reads (GET, HEAD) per second per client, a bucket of their "
        "own so that polling jobs does not slow submitting them; 0: reads are not limited")
    read_rate_limit_burst: int = Field(1000, ge=1, description="reads a client may send at once")
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="allowed origins (comma-separated in the environment); empty: no CORS")
    trusted_hosts: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="Host names, *.example.org allowed "
        "(comma-separated in the environment); empty: any")

    @field_validator("api_keys", "cors_origins", "trusted_hosts", mode="before")
    @classmethod
    def _lists(cls, value: object) -> object:
        return comma_list(value)

    @field_validator("trusted_hosts")
    @classmethod
    def _host_patterns(cls, hosts: list[str]) -> list[str]:
        # Starlette's TrustedHostMiddleware asserts on any other wildcard at start-up.
        for host in hosts:
            if "*" in host.removeprefix("*.") or not host.strip("*."):
                raise ValueError(f"{host!r}: a host name, or *.domain for its subdomains")
        return hosts


class HttpSettings(Group):
    """HTTP edge: connections and how long a client may take to send a request."""

    limit_concurrency: int = Field(
        1000, ge=1, description="open connections and tasks before uvicorn answers 503")
    keep_alive_s: float = Field(5.0, gt=0, description="idle keep-alive connection timeout")
    header_timeout_s: float = Field(10.0, gt=0, description="time to send the request headers")
    body_timeout_s: float = Field(30.0, gt=0, description="time to send the request body")
    max_header_bytes: int = Field(
        16_384, ge=1024, description="request line and headers' size, then 431 (a request "
        "head still arriving past it: 400)")


class SharedSettings(Group):
    """Shared mode: with REDIS_URL set, the Redis keys' namespace, its calls' timeout and
    the worker nodes' liveness."""

    redis_prefix: str = Field("planner", min_length=1, description="namespace of every key")
    redis_timeout_s: float = Field(2.0, gt=0, description="a Redis call slower than this fails")
    heartbeat_s: float = Field(1.0, gt=0, description="how often a worker node says it is alive")
    claim_idle_s: float = Field(
        5.0, gt=0, description="a running job whose node sent no heartbeat this long is taken over")


class PoolSettings(Group):
    """Worker processes: what each of the WORKERS processes may use."""

    worker_memory_mb: int | None = Field(
        4096, ge=256, description="address-space ceiling per worker process (RLIMIT_AS); "
        "a job that needs more fails alone with OUT_OF_MEMORY")
    worker_nice: int = Field(
        0, ge=0, le=19, description="how much lower a worker process's CPU priority is than "
        "the service's (nice): requests are answered promptly while the workers fill the cores "
        "(helps one client's many small jobs; costs workers' time under floods of streams)")
    worker_threads: int = Field(
        1, ge=1, le=256, description="threads a worker may split a large population's "
        "fitness over (agents x path segments of 8,192 and up, as the paper's 300 x 80; the "
        "1-D, 2-D and route searches), every answer the same; with 2 the paper's setting ran "
        "1.3-1.7 times faster as a job on 2 cores, at about twice the CPU time. Above 1, "
        "numba starts a thread per core in each worker (NUMBA_NUM_THREADS caps it): worth "
        "it only where cores outnumber busy workers")


class ServiceSettings(BaseSettings):
    # A group's field is PLANNER_<GROUP>__<FIELD>: settings.jobs.max_queue is
    # PLANNER_JOBS__MAX_QUEUE. Init values and the environment are merged field by field.
    # Forbidden extras catch a 0.2.0 keyword (ServiceSettings(max_queue=2)) instead of
    # ignoring it; other PLANNER_* variables (the client's PLANNER_API_KEY) are not read.
    model_config = SettingsConfigDict(env_prefix=ENV_PREFIX, env_nested_delimiter=NESTED,
                                      extra="forbid")

    host: str = Field(
        "127.0.0.1", description="address to listen on; any other than a loopback address "
        "needs API keys (or PLANNER_ACCESS__ALLOW_ANONYMOUS)")
    port: int = Field(8000, ge=0, le=65535, description="port to listen on")
    workers: int = Field(default_factory=usable_cpus, ge=0, le=256,
                         description="worker processes here; 0: a pure API replica (shared mode)")
    log_level: str = Field("info", description="log level of the service's loggers")
    log_format: Literal["text", "json"] = Field("text", description="json: one object a line")
    redis_url: str | None = Field(
        None, repr=False,
        description="redis://host:port/db: shared mode (job store and queue in Redis)")
    shutdown_grace_s: float = Field(
        10.0, ge=0, description="on SIGTERM, how long running jobs may take to stop")

    limits: LimitSettings = Field(default_factory=LimitSettings,
                                  description="Limits of a request")
    jobs: JobSettings = Field(default_factory=JobSettings,
                              description="Jobs, queue and retention")
    events: EventSettings = Field(default_factory=EventSettings,
                                  description="Progress, event streams and long-polls")
    access: AccessSettings = Field(default_factory=AccessSettings,
                                   description="Keys and access")
    http: HttpSettings = Field(default_factory=HttpSettings, description="HTTP edge")
    shared: SharedSettings = Field(default_factory=SharedSettings,
                                   description="Shared mode")
    pool: PoolSettings = Field(default_factory=PoolSettings, description="Worker processes")

    @model_validator(mode="after")
    def _someone_plans(self) -> ServiceSettings:
        if self.workers == 0 and self.redis_url is None:
            raise ValueError("PLANNER_WORKERS=0 (a pure API replica) needs PLANNER_REDIS_URL")
        return self


def groups() -> dict[str, type[BaseModel]]:
    """ServiceSettings' groups by field name: jobs -> JobSettings, ..."""
    return {name: field.annotation for name, field in ServiceSettings.model_fields.items()
            if isinstance(field.annotation, type) and issubclass(field.annotation, BaseModel)}


def variables() -> Iterator[tuple[str, str | None, str, FieldInfo]]:
    """Every setting: its environment variable, its group (None at the top), its name and
    its field, in declaration order."""
    nested = groups()
    for name, field in ServiceSettings.model_fields.items():
        if name in nested:
            for inner, inner_field in nested[name].model_fields.items():
                yield (f"{ENV_PREFIX}{name.upper()}{NESTED}{inner.upper()}", name, inner,
                       inner_field)
        else:
            yield f"{ENV_PREFIX}{name.upper()}", None, name, field


def moved_variables(environ: Mapping[str, str]) -> list[str]:
    """The variables of ``environ`` that named a grouped setting before 0.3.0, each as
    'OLD is now NEW': set, they would be ignored, so the service refuses to start."""
    return [f"{ENV_PREFIX}{name.upper()} is now {env}"
            for env, group, name, _ in variables()
            if group is not None and f"{ENV_PREFIX}{name.upper()}" in environ]
