"""Who is calling: the client name a request is served for, used to keep clients apart."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

# The one client of a service that runs without keys (loopback only by default).
ANONYMOUS = "anonymous"


def client_id(request: Request) -> str:
    """The authenticated client's name, or ANONYMOUS when authentication is off."""
    return getattr(request.state, "client", ANONYMOUS)


ClientId = Annotated[str, Depends(client_id)]
