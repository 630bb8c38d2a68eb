"""What runs inside a worker process: plans one job at a time, streams progress back."""

from __future__ import annotations

import ctypes
import os
import resource
import signal
import time
from multiprocessing.connection import Connection
from multiprocessing.context import BaseContext

import numpy as np

from planner import MapError, PlanProgress, plan
from planner.runtime import prepare_process
from service.messages import Failure, ProgressMessage, Ready, Result, Stop, Task


class CancelFlag:
    """A worker's cancel flag: one byte of memory that the service and the worker share.

    Not a multiprocessing Event: an Event's five semaphores are named system objects that
    only a normal interpreter exit releases, and uvicorn ends the service by re-raising
    SIGTERM once it has shut down, so every stop left the resource tracker warning of them.
    """

    def __init__(self, ctx: BaseContext) -> None:
        self._byte = ctx.RawValue(ctypes.c_bool, False)

    def set(self) -> None:
        self._byte.value = True

    def clear(self) -> None:
        self._byte.value = False

    def is_set(self) -> bool:
        return bool(self._byte.value)


def thinned(path: np.ndarray, points: int) -> list[list[float]]:
    """At most ``points`` vertices of ``path``, always keeping both ends."""
    if len(path) <= points:
        return path.tolist()
    keep = np.unique(np.linspace(0, len(path) - 1, points).round().astype(int))
    return path[keep].tolist()


def progress_payload(p: PlanProgress, with_path: bool, points: int) -> dict:
    payload = {"iteration": p.iteration, "iterations": p.iterations,
               "best_fitness": p.best_fitness, "best_length": p.best_length,
               "feasible": p.feasible}
    if with_path:
        payload["path"] = thinned(np.asarray(p.best_path), points)
    return payload


def run_job(conn: Connection, cancel: CancelFlag, task: Task, parent: int,
            threads: int = 1) -> None:
    last_sent = -float("inf")
    last: dict | None = None

    def on_progress(p: PlanProgress) -> bool:
        nonlocal last_sent, last
        stop = cancel.is_set() or os.getppid() != parent
        now = time.monotonic()
        if p.last and not stop:
            last = progress_payload(p, task.progress_path, task.progress_points)
        elif stop or p.iteration == 1 or now - last_sent >= task.progress_interval_s:
            last_sent = now
            payload = progress_payload(p, task.progress_path, task.progress_points)
            conn.send(ProgressMessage(task.job_id, payload))
        return stop

    try:
        result = plan(task.map, task.settings, on_progress=on_progress, threads=threads)
    except MapError as exc:
        conn.send(Failure(task.job_id, exc.code, exc.message))
    except ValueError as exc:
        conn.send(Failure(task.job_id, "INVALID_REQUEST", str(exc)))
    except MemoryError:
        conn.send(Failure(task.job_id, "OUT_OF_MEMORY",
                          "the job needs more memory than a worker may use"))
    except Exception as exc:  # a planner bug must fail its job, not the worker
        conn.send(Failure(task.job_id, "INTERNAL", f"planner failed: {type(exc).__name__}"))
    else:
        conn.send(Result(task.job_id, result.to_dict(), last))


def worker_main(conn: Connection, cancel: CancelFlag, memory_limit_mb: int | None = None,
                nice: int = 0, threads: int = 1) -> None:
    """Serve tasks from ``conn`` until it sends Stop or closes.

    Signals meant for the service (Ctrl-C reaches the whole process group) are ignored:
    the parent decides when a worker stops, and a worker whose parent has gone stops at
    its next iteration or read. The parent clears ``cancel`` before it sends a task, so a
    cancel that arrives before the task is read still stops it. With ``memory_limit_mb``,
    an allocation past the ceiling raises MemoryError in this worker only. ``nice`` lowers
    the worker's CPU priority below its parent's: on a machine whose cores the workers
    fill, the event loop that admits and answers requests still runs when it has work.
    ``threads``: how many threads a large population's fitness may use here (numba starts
    its pool, a thread per core, at the first such plan: after the nice, so its threads
    share it).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if nice:
        os.nice(nice)
    prepare_process()
    if memory_limit_mb is not None:
        ceiling = memory_limit_mb * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (ceiling, ceiling))
    parent = os.getppid()
    try:
        conn.send(Ready())
        while True:
            message = conn.recv()
            if isinstance(message, Stop):
                return
            run_job(conn, cancel, message, parent, threads)
    except (EOFError, BrokenPipeError):
        return
