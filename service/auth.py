"""Who is calling: API keys, the middleware that checks them, and the client name a request
is served for (used to keep clients apart)."""

from __future__ import annotations

import hmac
import ipaddress
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

from fastapi import Depends, Request
from starlette.types import ASGIApp, Receive, Scope, Send

from service.auth_throttle import FailureThrottle, source_of
from service.buckets import Buckets
from service.errors import problem_response
from service.problems import problem
from service.settings import ServiceSettings

log = logging.getLogger("service.auth")

# The one client of a service that runs without keys (loopback only by default).
ANONYMOUS = "anonymous"
# Paths that answer without a key: probes and the viewer; docs and metrics by settings.
PROBE_PATHS = ("/healthz", "/readyz", "/")
DOCS_PATHS = ("/docs", "/openapi.json")


async def client_id(request: Request) -> str:
    """The authenticated client's name, or ANONYMOUS when authentication is off.

    async although it never waits: FastAPI runs a plain function dependency in a thread."""
    return getattr(request.state, "client", ANONYMOUS)


ClientId = Annotated[str, Depends(client_id)]


class KeyConfigError(ValueError):
    """A malformed key list; the message names the entry, never the key."""


@dataclass(frozen=True)
class KeyRing:
    """Client names by API key; a lookup compares against every key in constant time."""

    entries: tuple[tuple[bytes, str], ...]

    def client(self, key: bytes) -> str | None:
        found = None
        for candidate, name in self.entries:
            # No early exit: the time taken does not tell which key (or prefix) matched.
            if hmac.compare_digest(candidate, key):
                found = name
        return found

    def __repr__(self) -> str:  # keys must never reach a log line
        return f"KeyRing({len(self.entries)} keys)"


def _entry(name: str, key: str, where: str) -> tuple[bytes, str]:
    if not name or not key or any(c.isspace() for c in name + key):
        raise KeyConfigError(f"{where}: expected a client name and a key without spaces")
    if len(key) < 16:
        raise KeyConfigError(f"{where}: the key of client {name!r} is shorter than 16 characters")
    return key.encode(), name


def parse_keys(pairs: list[str]) -> list[tuple[bytes, str]]:
    """``client-name:key`` pairs (PLANNER_ACCESS__API_KEYS, split at its commas)."""
    entries = []
    for i, pair in enumerate(pairs):
        where = f"PLANNER_ACCESS__API_KEYS entry {i + 1}"
        name, sep, key = pair.partition(":")
        if not sep:
            raise KeyConfigError(f"{where}: expected client-name:key")
        entries.append(_entry(name.strip(), key.strip(), where))
    return entries


def parse_key_file(text: str, source: str) -> list[tuple[bytes, str]]:
    """One ``client-name key`` a line; blank lines and lines starting with # are skipped."""
    entries = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        if len(parts) != 2:
            raise KeyConfigError(f"{source} line {number}: expected 'client-name key'")
        entries.append(_entry(parts[0], parts[1], f"{source} line {number}"))
    return entries


def load_keys(settings: ServiceSettings) -> KeyRing | None:
    """The configured keys, or None when authentication is off."""
    entries = parse_keys(settings.access.api_keys)
    if settings.access.api_keys_file:
        path = Path(settings.access.api_keys_file)
        try:
            text = path.read_text()
        except OSError as exc:
            raise KeyConfigError(f"PLANNER_ACCESS__API_KEYS_FILE {path}: {exc.strerror}") from None
        entries += parse_key_file(text, str(path))
    keys = [k for k, _ in entries]
    if len(set(keys)) != len(keys):
        raise KeyConfigError("the same key is given to more than one client entry")
    return KeyRing(tuple(entries)) if entries else None


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def exposure_error(settings: ServiceSettings, keys: KeyRing | None) -> str | None:
    """Why the service must not start as configured, or None."""
    if keys is None and not is_loopback(settings.host) and not settings.access.allow_anonymous:
        return (f"refusing to serve without API keys on {settings.host}, which is not a "
                "loopback address: set PLANNER_ACCESS__API_KEYS or "
                "PLANNER_ACCESS__API_KEYS_FILE, or PLANNER_ACCESS__ALLOW_ANONYMOUS=true to serve "
                "every client as 'anonymous'")
    return None


def open_path(path: str, settings: ServiceSettings) -> bool:
    if path in PROBE_PATHS or path.startswith("/static/"):
        return True
    if settings.access.open_docs and (path in DOCS_PATHS or path.startswith("/docs/")):
        return True
    return settings.access.open_metrics and path == "/metrics"


def bearer(scope: Scope) -> bytes | None:
    for name, value in scope["headers"]:
        if name == b"authorization":
            scheme, _, token = value.partition(b" ")
            return token.strip() if scheme.lower() == b"bearer" and token.strip() else None
    return None


class Authenticate:
    """Set ``scope["state"]["client"]`` from the bearer key, or answer 401. An address past
    its budget of failed checks gets 429 AUTH_THROTTLED instead of a check, so it cannot
    go on guessing; only keys that authenticated from it before still work (matched by
    digest, not checked against the key ring), so a client behind the same NAT or proxy
    keeps working."""

    def __init__(self, app: ASGIApp, keys: KeyRing | None, settings: ServiceSettings,
                 buckets: Buckets | None = None) -> None:
        self.app, self.keys, self.settings = app, keys, settings
        self.throttle = FailureThrottle(settings.access.auth_failure_budget,
                                        settings.access.auth_failure_window_s,
                                        settings.access.max_auth_sources, buckets)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        state = scope.setdefault("state", {})
        if self.keys is None:
            state["client"] = ANONYMOUS
            await self.app(scope, receive, send)
            return
        # The peer as uvicorn gives it: behind a proxy that is the proxy, unless uvicorn
        # takes the client from X-Forwarded-For (FORWARDED_ALLOW_IPS names the proxy).
        source = source_of(scope["client"][0] if scope.get("client") else None)
        token = bearer(scope)
        open_path_ = open_path(scope["path"], self.settings)
        # A key that authenticated from this address before passes on its digest alone,
        # throttled or not, and spends nothing.
        name = None if token is None else self.throttle.known(source, token)
        if name is None and (token is not None or not open_path_):
            # A key check, or a missing key on a protected path, spends a check of the
            # address's budget first; a right key gets it back. A wrong key counts wherever
            # it is sent, open paths too, or their answers (served as anonymous, or
            # rate-limited apart from the key's client) would tell right keys from wrong.
            spent = await self.throttle.spend(source)
            if spent.wait > 0:
                if not open_path_:
                    response = problem_response(
                        problem(429, "AUTH_THROTTLED", "too many failed authentications "
                                "from this address; retry later", retry_after=spent.wait),
                        headers={"Retry-After": str(max(1, math.ceil(spent.wait)))})
                    await response(scope, receive, send)
                    return
            elif token is not None and (name := self.keys.client(token)):
                await self.throttle.refund(source)
            elif spent.emptied:
                log.warning("%s spent its budget of %d failed key checks; throttled",
                            source, self.settings.access.auth_failure_budget)
        if name:
            self.throttle.succeeded(source, token, name)
            state["client"] = name
        elif not open_path_:
            detail = ("a valid API key is required: send Authorization: Bearer <key>"
                      if token is None else "the API key is not valid")
            response = problem_response(
                problem(401, "UNAUTHORIZED", detail),
                headers={"WWW-Authenticate": 'Bearer realm="planner"'})
            await response(scope, receive, send)
            return
        else:
            state["client"] = ANONYMOUS
        await self.app(scope, receive, send)
