"""A worker node: PLANNER_WORKERS processes planning jobs from the shared queue, no HTTP."""

from __future__ import annotations

import asyncio
import logging
import os
import signal

from service.dispatch import Dispatcher
from service.logs import configure_logging
from service.metrics import ServiceMetrics
from service.settings import ServiceSettings, moved_variables

log = logging.getLogger("service.worker")


async def run_node(settings: ServiceSettings) -> None:
    """Plan until SIGTERM or SIGINT, then hand back what does not finish within the grace."""
    from service.shared import connect  # needs the redis extra

    store, queue = connect(settings)
    dispatcher = Dispatcher(settings, store, queue, ServiceMetrics())
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    dispatcher.start()
    log.info("worker node %s: %d processes on %s", dispatcher.node, settings.workers,
             settings.shared.redis_prefix)
    await stop.wait()
    log.info("worker node %s stopping (grace %g s)", dispatcher.node,
             settings.shutdown_grace_s)
    await dispatcher.shutdown(settings.shutdown_grace_s, hand_back=True)
    await store.close()


def main() -> None:
    if moved := moved_variables(os.environ):
        # Left as they are, they would be ignored: the node would run on defaults.
        raise SystemExit(f"planner worker: renamed in 0.3.0: {'; '.join(moved)}")
    settings = ServiceSettings()
    configure_logging(settings.log_level, settings.log_format)
    if settings.redis_url is None:
        raise SystemExit("python -m service.worker needs PLANNER_REDIS_URL (shared mode)")
    if settings.workers < 1:
        raise SystemExit("a worker node needs PLANNER_WORKERS >= 1")
    asyncio.run(run_node(settings))
