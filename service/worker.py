"""What runs inside a worker process: plans one job at a time, streams progress back."""

from __future__ import annotations

import os
import signal
import time
from multiprocessing.connection import Connection
from multiprocessing.synchronize import Event

from planner import MapError, PlanProgress, plan
from planner.runtime import prepare_process


def progress_payload(p: PlanProgress, with_path: bool) -> dict:
    payload = {"iteration": p.iteration, "iterations": p.iterations,
               "best_fitness": p.best_fitness, "best_length": p.best_length,
               "feasible": p.feasible}
    if with_path:
        payload["path"] = p.best_path.tolist()
    return payload


def run_job(conn: Connection, cancel: Event, job_id: str, task: dict, parent: int) -> None:
    interval = task["progress_interval_s"]
    last_sent = [-float("inf")]

    def on_progress(p: PlanProgress) -> bool:
        stop = cancel.is_set() or os.getppid() != parent
        now = time.monotonic()
        if stop or p.iteration in (1, p.iterations) or now - last_sent[0] >= interval:
            last_sent[0] = now
            conn.send(("progress", job_id, progress_payload(p, task["progress_path"])))
        return stop

    try:
        result = plan(task["map"], task["settings"], on_progress=on_progress)
    except MapError as exc:
        conn.send(("error", job_id, exc.code, exc.message))
    except ValueError as exc:
        conn.send(("error", job_id, "INVALID_REQUEST", str(exc)))
    except Exception as exc:  # a planner bug must fail its job, not the worker
        conn.send(("error", job_id, "INTERNAL", f"planner failed: {exc!r}"))
    else:
        conn.send(("result", job_id, result))


def worker_main(conn: Connection, cancel: Event) -> None:
    """Serve tasks from ``conn`` until it sends None or closes.

    Signals meant for the service (Ctrl-C reaches the whole process group) are ignored:
    the parent decides when a worker stops, and a worker whose parent has gone stops at
    its next iteration or read.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    prepare_process()
    parent = os.getppid()
    try:
        conn.send(("ready", None))
        while True:
            message = conn.recv()
            if message is None:
                return
            job_id, task = message
            cancel.clear()
            run_job(conn, cancel, job_id, task, parent)
    except (EOFError, BrokenPipeError):
        return
