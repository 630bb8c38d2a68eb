"""ASGI middleware of the HTTP edge: JSON bodies (type, size, time, syntax), header size,
trusted hosts, per-client rate limits, per-request metrics and log lines, and clients that
leave a stream."""

from __future__ import annotations

import asyncio
import json
import logging
import math
import sys
import time
from dataclasses import dataclass

import anyio
import anyio.to_thread
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.routing import BaseRoute, Match, Router
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.auth import ANONYMOUS
from service.buckets import Buckets, Policy
from service.errors import problem_response
from service.metrics import ServiceMetrics
from service.problems import problem
from service.schemas import FieldError, ProblemDetails

log = logging.getLogger("service.http")
BODY_METHODS = (b"POST", b"PUT", b"PATCH")
# The methods a route of this service may take, as ``Allow`` lists them.
ROUTE_METHODS = ("GET", "POST", "PUT", "PATCH", "DELETE")
KNOWN_METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})
# Bodies up to this size are parsed on the event loop (about a millisecond at worst, for
# 16 kB of empty objects; a map of a hundred discs is under 5 kB); larger ones in a thread,
# so that a megabyte of JSON never holds up other requests.
INLINE_CHECK_BYTES = 16 * 1024


class BadBody(Exception):
    """A request body refused before the app sees it; ``args`` are a problem's fields."""

    def __init__(self, status: int, code: str, detail: str,
                 loc: list[str | int] | None = None) -> None:
        super().__init__(status, code, detail)
        self.status, self.code, self.detail, self.loc = status, code, detail, loc

    def problem(self) -> ProblemDetails:
        errors = None if self.loc is None else [
            FieldError(loc=self.loc, msg=self.detail, type=self.code.lower())]
        return problem(self.status, self.code, self.detail, errors=errors)


def header(scope: Scope, name: bytes) -> bytes | None:
    return next((v for k, v in scope["headers"] if k == name), None)


def is_json(content_type: bytes | None) -> bool:
    """Only application/json itself: application/evil+json and text/plain are not it."""
    if content_type is None:
        return False
    media = content_type.split(b";", 1)[0].strip().lower()
    return media == b"application/json"


@dataclass(frozen=True)
class BodyShape:
    """What a plan request can hold, checked before the models see it: a model's error
    list grows with the body (600,000 errors for 2.4 MB of bad obstacles took the event
    loop for seconds), so a body with more obstacles or more keys than a plan of this
    service's limits could have is refused at once; so is one with more polygon vertices
    (each bad vertex is an error of its own)."""

    max_obstacles: int
    max_polygon_vertices: int
    max_batch_jobs: int = 100

    @property
    def max_keys(self) -> int:
        return 3 * self.max_obstacles + 200  # x, y, r per disc; the rest has fewer than 50

    def check(self, body: bytes) -> None:
        """Raise BadBody unless ``body`` is JSON in UTF-8 without duplicate keys, of a size
        a plan request can have (NaN and Infinity pass: the models name their field)."""
        try:
            text = body.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise BadBody(400, "INVALID_JSON", f"body is not UTF-8 (byte {exc.start})") from None
        keys = 0

        def unique_keys(pairs: list[tuple[str, object]]) -> dict:
            nonlocal keys
            keys += len(pairs)
            out = dict(pairs)
            if len(out) != len(pairs):
                seen: set[str] = set()
                dup = next(k for k, _ in pairs if k in seen or seen.add(k))
                raise BadBody(400, "INVALID_JSON", f"duplicate key {dup[:100]!r} in an object")
            return out

        try:
            data = json.loads(text, object_pairs_hook=unique_keys)
        except json.JSONDecodeError as exc:
            raise BadBody(400, "INVALID_JSON",
                          f"{exc.msg} at line {exc.lineno} column {exc.colno}") from None
        except RecursionError:
            raise BadBody(400, "INVALID_JSON", "JSON nested too deeply") from None
        except ValueError:
            # Not a JSONDecodeError: an integer literal longer than Python converts
            # (sys.set_int_max_str_digits), which would otherwise end as a 500.
            raise BadBody(400, "INVALID_JSON", "an integer in the body has more than "
                          f"{sys.get_int_max_str_digits():,} digits") from None
        if isinstance(data, dict) and isinstance(data.get("jobs"), list) and "map" not in data:
            # A batch: each plan is held to the bounds below on its own, as it is validated
            # (routers.jobs.submit_batch), so that one plan's fault costs only that plan.
            jobs = data["jobs"]
            if len(jobs) > self.max_batch_jobs:
                raise BadBody(422, "LIMIT_EXCEEDED", f"a batch of {len(jobs)} jobs exceeds "
                              f"this service's limit of {self.max_batch_jobs}", ["body", "jobs"])
            if keys > self.max_keys * max(1, len(data["jobs"])):
                raise BadBody(422, "LIMIT_EXCEEDED", f"the body has {keys} object keys; a "
                              f"batch of {len(data['jobs'])} plans within this service's "
                              f"limits has at most {self.max_keys} each", ["body"])
            return
        if (fault := self.fault(data, keys)) is not None:
            raise fault

    def fault(self, data: object, keys: int) -> BadBody | None:
        """What is wrong with the parsed plan request ``data`` of ``keys`` object keys for
        its size, if anything."""
        area = data.get("map") if isinstance(data, dict) else None
        obstacles = area.get("obstacles") if isinstance(area, dict) else None
        if isinstance(obstacles, list) and len(obstacles) > self.max_obstacles:
            return BadBody(422, "LIMIT_EXCEEDED", f"obstacle count {len(obstacles)} exceeds "
                           f"this service's limit of {self.max_obstacles}",
                           ["body", "map", "obstacles"])
        if isinstance(obstacles, list):
            vertices = sum(len(o["points"]) for o in obstacles
                           if isinstance(o, dict) and isinstance(o.get("points"), list))
            if vertices > self.max_polygon_vertices:
                return BadBody(422, "LIMIT_EXCEEDED", f"polygon vertex count {vertices} "
                               f"exceeds this service's limit of {self.max_polygon_vertices}",
                               ["body", "map", "obstacles"])
        if keys > self.max_keys:
            return BadBody(422, "LIMIT_EXCEEDED", f"the body has {keys} object keys; a plan "
                           f"request within this service's limits has at most {self.max_keys}",
                           ["body"])
        return None


def object_keys(data: object) -> int:
    """The keys of every JSON object in ``data``."""
    count, stack = 0, [data]
    while stack:
        item = stack.pop()
        if isinstance(item, dict):
            count += len(item)
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
    return count


class Methods:
    """405 METHOD_NOT_ALLOWED, with the path's methods in ``Allow``, for a method the path
    does not take, and 404 for a path no route has: before the body checks, which would
    otherwise answer a PUT or PATCH with 415. HEAD is answered as GET without the body (a
    stream ends after its headers)."""

    def __init__(self, app: ASGIApp, router: Router, routes: list[BaseRoute]) -> None:
        self.app, self.router = app, router
        # The API's routes by their literal paths: a path that names a route of its own is
        # that route's only, so GET /v1/jobs/batch is not a read of the job "batch".
        self.literal: dict[str, list[BaseRoute]] = {}
        for route in routes:
            self.literal.setdefault(getattr(route, "path", ""), []).append(route)

    def _takes(self, scope: Scope, method: str) -> bool:
        probe = {**scope, "method": method}
        routes = self.literal.get(scope["path"]) or self.router.routes
        return any(route.matches(probe)[0] is Match.FULL for route in routes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or self._takes(scope, scope["method"]):
            await self.app(scope, receive, send)
            return
        if scope["method"] == "HEAD" and self._takes(scope, "GET"):
            await self._head(scope, receive, send)
            return
        allowed = [m for m in ROUTE_METHODS if self._takes(scope, m)]
        if not allowed:
            # No such path, whatever the method (a PUT's body is never read for it).
            response = problem_response(problem(404, "NOT_FOUND", "Not Found"),
                                        headers={"Connection": "close"})
        else:
            if "GET" in allowed:
                allowed.append("HEAD")
            response = problem_response(
                problem(405, "METHOD_NOT_ALLOWED",
                        f"{scope['method'][:20]} is not a method of {scope['path'][:200]}; it "
                        f"takes {', '.join(allowed)}"),
                # An unread body must not be taken as the next request.
                headers={"Allow": ", ".join(allowed), "Connection": "close"})
        await response(scope, receive, send)

    async def _head(self, scope: Scope, receive: Receive, send: Send) -> None:
        started = False

        async def head_receive() -> Message:
            # Once the headers are out the client has what it asked for: a stream's
            # generator sees it leave and stops.
            return {"type": "http.disconnect"} if started else await receive()

        async def head_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                await send(message)
                await send({"type": "http.response.body", "body": b"", "more_body": False})

        await self.app({**scope, "method": "GET"}, head_receive, head_send)


class JsonBody:
    """Bodies of POST, PUT and PATCH: application/json, at most ``limit`` bytes, sent within
    ``timeout_s``, strict JSON (large ones checked off the event loop); then replayed to
    the app."""

    def __init__(self, app: ASGIApp, limit: int, timeout_s: float, shape: BodyShape) -> None:
        self.app, self.limit, self.timeout_s, self.shape = app, limit, timeout_s, shape

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"].encode() not in BODY_METHODS:
            await self.app(scope, receive, send)
            return
        try:
            body = await self._read(scope, receive)
        except BadBody as exc:
            # Close the connection: the rest of an unread body must not be taken as a request.
            await problem_response(exc.problem(),
                                   headers={"Connection": "close"})(scope, receive, send)
            return
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()  # after the body: a disconnect, when the client leaves

        await self.app(scope, replay, send)

    async def _read(self, scope: Scope, receive: Receive) -> bytes:
        declared = header(scope, b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            raise BadBody(413, "PAYLOAD_TOO_LARGE", f"request body exceeds {self.limit:,} bytes")
        if not is_json(header(scope, b"content-type")):
            raise BadBody(415, "UNSUPPORTED_MEDIA_TYPE",
                          "send the body as Content-Type: application/json")
        coding = (header(scope, b"content-encoding") or b"identity").strip().lower()
        if coding != b"identity":
            raise BadBody(415, "UNSUPPORTED_MEDIA_TYPE",
                          f"Content-Encoding {coding.decode('latin-1')[:40]} is not accepted: "
                          "send the body uncompressed")
        chunks, size = [], 0
        try:
            async with asyncio.timeout(self.timeout_s):
                while True:
                    message = await receive()
                    if message["type"] == "http.disconnect":
                        raise BadBody(400, "INVALID_JSON", "the client left before the body ended")
                    size += len(message.get("body", b""))
                    if size > self.limit:
                        raise BadBody(413, "PAYLOAD_TOO_LARGE",
                                      f"request body exceeds {self.limit:,} bytes")
                    chunks.append(message.get("body", b""))
                    if not message.get("more_body", False):
                        break
        except TimeoutError:
            raise BadBody(408, "REQUEST_TIMEOUT",
                          f"the body was not sent within {self.timeout_s:g} s") from None
        body = b"".join(chunks)
        if len(body) > INLINE_CHECK_BYTES:
            await anyio.to_thread.run_sync(self.shape.check, body)
        else:
            self.shape.check(body)
        return body


class HeaderLimit:
    """431 HEADERS_TOO_LARGE for request headers over ``limit`` bytes. The protocol's cap
    (service.http) counts only a head still arriving: one that comes in a single read
    passes it at any size, as one huge header or thousands of small ones."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            # The request line (method, target, version) and each header as sent: name,
            # ": ", value, CRLF; a long query string counts like a long header.
            target = (scope.get("raw_path") or scope["path"].encode()) + (
                b"?" + scope["query_string"] if scope.get("query_string") else b"")
            size = len(scope["method"]) + len(target) + len(" HTTP/1.1\r\n") + 1 + sum(
                len(name) + len(value) + 4 for name, value in scope["headers"])
            if size > self.limit:
                response = problem_response(
                    problem(431, "HEADERS_TOO_LARGE",
                            f"request line and headers exceed {self.limit:,} bytes"),
                    # An unread body must not be taken as the next request.
                    headers={"Connection": "close"})
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


class TrustedHosts:
    """Starlette's TrustedHostMiddleware decides which Host headers pass (``*.x``
    allowed); the ones it refuses get a 400 INVALID_HOST problem document, like every other
    refusal, instead of its plain-text answer."""

    PASSED = "planner.host_passed"

    def __init__(self, app: ASGIApp, hosts: list[str]) -> None:
        self.app = app
        self.check = TrustedHostMiddleware(self._passed, allowed_hosts=hosts,
                                           www_redirect=False)

    async def _passed(self, scope: Scope, receive: Receive, send: Send) -> None:
        scope[self.PASSED] = True
        await self.app(scope, receive, send)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def answer(message: Message) -> None:
            if scope.get(self.PASSED):
                await send(message)
            elif message["type"] == "http.response.start":  # the refusal, in our words
                await problem_response(problem(
                    400, "INVALID_HOST", "the Host header is not one this service answers to"
                ))(scope, receive, send)

        await self.check(scope, receive, answer)


class RateLimit:
    """A token bucket per client and policy for the API paths: reads (GET, HEAD) have their
    own (or none), so that polling many jobs does not use up what submitting them needs.
    The buckets are this process's, or in shared mode Redis's (deployment-wide). Past it,
    429 RATE_LIMITED with the seconds until the next token in Retry-After; every limited
    answer carries RateLimit-Policy and RateLimit (the tokens left, and the seconds until
    the bucket is full again)."""

    def __init__(self, app: ASGIApp, submit: Policy, read: Policy | None,
                 exempt: tuple[str, ...], buckets: Buckets) -> None:
        self.app, self.submit, self.read, self.exempt = app, submit, read, exempt
        self.buckets = buckets

    def _who(self, scope: Scope) -> str:
        client = scope.get("state", {}).get("client", ANONYMOUS)
        if client != ANONYMOUS:
            return client
        peer = scope.get("client")
        return f"{ANONYMOUS}@{peer[0] if peer else '-'}"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["path"].startswith(self.exempt):
            await self.app(scope, receive, send)
            return
        policy = self.read if scope["method"] in ("GET", "HEAD") else self.submit
        if policy is None:
            await self.app(scope, receive, send)
            return
        taken = await self.buckets.take(self._who(scope), policy)
        wait, left = taken.wait, taken.left
        full_in = max(0, math.ceil((policy.burst - left) / policy.rate))
        announced = [(b"ratelimit-policy", policy.header.encode()),
                     (b"ratelimit", f'"{policy.name}";r={math.floor(left)};t={full_in}'.encode())]
        if wait > 0:
            response = problem_response(
                problem(429, "RATE_LIMITED",
                        f"more than {policy.rate:g} {policy.name} requests a second; retry "
                        "later", retry_after=wait),
                headers={"Retry-After": str(max(1, math.ceil(wait)))})
            response.raw_headers.extend(announced)
            await response(scope, receive, send)
            return

        async def with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                message["headers"] = [*message.get("headers", ()), *announced]
            await send(message)

        await self.app(scope, receive, with_headers)


GONE = (anyio.BrokenResourceError, anyio.ClosedResourceError)


class ClientGone:
    """A streamed answer whose client has left ends quietly. FastAPI's SSE keep-alive
    task may be writing when the client disconnects and then raises anyio's
    BrokenResourceError (fastapi discussion #15725): without this, about one stream in
    three that a client closed was logged as an unhandled error with its traceback."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        started = False

        async def watch(message: Message) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, watch)
        except (*GONE, BaseExceptionGroup) as exc:
            rest = exc.split(GONE)[1] if isinstance(exc, BaseExceptionGroup) else None
            if not started or rest is not None:  # not only a client that left mid-answer
                raise
            log.debug("client left during the answer to %s", scope.get("path"))


class RequestMetrics:
    """Count requests by method, route template and status, and log one line for each."""

    def __init__(self, app: ASGIApp, metrics: ServiceMetrics) -> None:
        self.app, self.metrics = app, metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        status = [500]
        started = time.perf_counter()

        async def capture(message: Message) -> None:
            if message["type"] == "http.response.start":
                status[0] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, capture)
        finally:
            route = scope.get("route")
            template = getattr(route, "path", "unmatched")
            # A label per raw method would let clients grow the registry without bound.
            method = scope["method"] if scope["method"] in KNOWN_METHODS else "other"
            self.metrics.requests.labels(method, template, str(status[0])).inc()
            client = scope.get("state", {}).get("client", ANONYMOUS)
            log.info("%s %s %d %.1f ms client=%s", method, scope["path"][:200], status[0],
                     1000 * (time.perf_counter() - started), client,
                     extra={"method": method, "path": scope["path"][:200],
                            "route": template, "status": status[0], "client": client,
                            "duration_ms": round(1000 * (time.perf_counter() - started), 2)})
