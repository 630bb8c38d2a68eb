"""The uvicorn server the service runs in: on shutdown it ends the jobs before it waits for
connections to drain, so open event streams get their final event and close by themselves."""

from __future__ import annotations

import socket

import uvicorn
from fastapi import FastAPI


class PlannerServer(uvicorn.Server):
    def __init__(self, config: uvicorn.Config, app: FastAPI) -> None:
        super().__init__(config)
        self.planner = app

    async def shutdown(self, sockets: list[socket.socket] | None = None) -> None:
        # uvicorn waits for connections to close before the lifespan's shutdown runs, and an
        # event stream closes only once its job ends: end the jobs first.
        for server in self.servers:
            server.close()  # no new connections meanwhile
        manager = getattr(self.planner.state, "manager", None)
        if manager is not None:
            await manager.end_jobs()
        await super().shutdown(sockets)
