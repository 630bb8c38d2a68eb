"""Writes docs/configuration.md from service/settings.py: every PLANNER_* variable, its
default and its description.

    python docs/gen_config.py           # rewrite docs/configuration.md
    python docs/gen_config.py --check   # exit 1 if the page is out of date

A field's description comes from its ``Field(description=...)``, and NOTES adds what a
one-line description cannot say. tests/test_docs.py checks that the page matches this
output.
"""

from __future__ import annotations

import sys
from pathlib import Path

from pydantic_core import PydanticUndefined

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from service.settings import ServiceSettings  # noqa: E402

PAGE = ROOT / "docs" / "configuration.md"


# What a one-line description cannot say.
NOTES = {
    "workers": "Default: the CPUs this process may run on (its affinity mask, so a "
               "container's cpuset).",
    "max_queue": "Jobs queued in the whole deployment; a client alone may fill it, and its "
                 "share is QUEUE_SHARE while others wait.",
    "max_path_samples": "A request past it is 422 LIMIT_EXCEEDED.",
    "kill_grace_s": "The killed worker is replaced.",
    "api_keys": "Keys of 16 characters or more. With keys (here or in API_KEYS_FILE) "
                "every request but the open paths needs `Authorization: Bearer <key>`.",
    "api_keys_file": "`#` starts a comment.",
    "rate_limit_per_s": "A token bucket per client (per address for `anonymous`); past it, "
                        "429 RATE_LIMITED with Retry-After. Answers carry the IETF draft's "
                        "RateLimit-Policy and RateLimit headers.",
    "auth_failure_budget": "Counted per source address (IPv6 by /64); see "
                           "[security](security.md).",
    "trusted_hosts": "Other Host headers get 400 INVALID_HOST.",
    "redis_url": "Unset: embedded mode (in-memory store and queue). Needs the `redis` extra.",
    "redis_timeout_s": "Such a call answers 503 STORE_UNAVAILABLE with Retry-After.",
    "max_attempts": "Above 1, another worker takes over the job of a worker that died "
                    "(a `retry` event says so).",
    "heartbeat_s": "A node's key lives 3 heartbeats.",
    "worker_memory_mb": "A worker with its compiled kernels maps about 500 MB before its "
                        "first plan.",
    "max_event_log_bytes": "GET still shows the latest progress; the final event is "
                           "always logged.",
    "max_subscribers_per_job": "The 429's code is TOO_MANY_SUBSCRIBERS. Each event is encoded "
                               "once, when it is logged, and sent as it is to every "
                               "subscriber.",
    "max_progress_points": "A progress event's path is thinned to this many vertices, ends "
                           "kept; the result keeps every one.",
}

GROUPS = [
    ("Process", ["host", "port", "workers", "log_level", "log_format", "shutdown_grace_s"]),
    ("Limits of a request", ["max_obstacles", "max_polygon_vertices", "max_grid_cells",
                             "max_population", "max_iterations", "max_nodes",
                             "max_samples_per_segment", "max_path_samples", "max_body_bytes",
                             "sync_budget", "sync_time_limit_s", "max_job_time_s",
                             "max_batch_jobs", "max_wait_s", "max_waits_per_client",
                             "kill_grace_s",
                             "worker_memory_mb", "worker_nice"]),
    ("Jobs, queue and retention", ["max_queue", "queue_share", "admission_wait_s",
                                   "max_attempts", "job_ttl_s",
                                   "max_jobs_kept", "max_kept_jobs_bytes", "job_json_cache_bytes",
                                   "progress_interval_s", "max_progress_points",
                                   "max_event_log_bytes", "max_event_logs_bytes",
                                   "max_feed_events",
                                   "max_subscribers_per_job"]),
    ("Shared mode (Redis)", ["redis_url", "redis_prefix", "redis_timeout_s", "heartbeat_s",
                             "claim_idle_s"]),
    ("Keys and access", ["api_keys", "api_keys_file", "allow_anonymous", "open_docs",
                         "open_metrics", "auth_failure_budget", "auth_failure_window_s",
                         "max_auth_sources", "rate_limit_per_s", "rate_limit_burst",
                         "read_rate_limit_per_s", "read_rate_limit_burst"]),
    ("HTTP edge", ["cors_origins", "trusted_hosts", "limit_concurrency", "keep_alive_s",
                   "header_timeout_s", "body_timeout_s", "max_header_bytes",
                   "max_validation_errors"]),
]

HEAD = """# Configuration

Every field of `service/settings.py` is an environment variable with the prefix
`PLANNER_`; `python -m service` and `python -m service.worker` read them at start-up (an
invalid value stops the process with pydantic's message). `PLANNER_WORKERS=0` (a pure API
replica) needs `PLANNER_REDIS_URL`. The limits a running service applies are also in
`GET /v1/algorithms`, and `/openapi.json` shows them in the schema.

This page is generated by `python docs/gen_config.py` from the settings' field
descriptions; `tests/test_docs.py` fails when it is out of date.
"""


def default(name: str) -> str:
    field = ServiceSettings.model_fields[name]
    if field.default_factory is not None:
        return "CPU count"
    value = field.default
    if value is PydanticUndefined or value is None:
        return "unset"
    if isinstance(value, bool):
        return f"`{str(value).lower()}`"
    if isinstance(value, float):
        return f"{int(value):,}" if value.is_integer() else str(value)
    if isinstance(value, int):
        return str(value) if name == "port" else f"{value:,}"
    if value == "":
        return "empty"
    return f"`{value}`"


def describe(name: str) -> str:
    field = ServiceSettings.model_fields[name]
    text = field.description
    if not text.endswith("."):
        text += "."
    if name in NOTES:
        text += " " + NOTES[name]
    return text.replace("|", "\\|").replace("*", "\\*")


def render() -> str:
    names = list(ServiceSettings.model_fields)
    grouped = [n for _, group in GROUPS for n in group]
    missing = sorted(set(names) - set(grouped))
    if missing or len(grouped) != len(set(grouped)):
        raise SystemExit(f"docs/gen_config.py: group these settings: {missing}")
    out = [HEAD]
    for title, group in GROUPS:
        out += [f"## {title}", "", "| variable | default | description |", "|---|---|---|"]
        out += [f"| `PLANNER_{n.upper()}` | {default(n)} | {describe(n)} |" for n in group]
        out.append("")
    return "\n".join(out)


def main(argv: list[str]) -> int:
    text = render()
    if "--check" in argv:
        if PAGE.read_text() != text:
            print("docs/configuration.md is out of date: run python docs/gen_config.py")
            return 1
        return 0
    PAGE.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
