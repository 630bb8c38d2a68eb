"""Synchronous and asynchronous clients: plan, submit (one or many), get, cancel, wait,
stream a job's events, and follow many jobs to their ends."""

from __future__ import annotations

import asyncio
import json
import math
import os
import time
from collections.abc import AsyncIterator, Iterable, Iterator
from typing import Any

import httpx
from httpx_sse import aconnect_sse, connect_sse

# tenacity rather than stamina: stamina retries only on exceptions, adds jitter and a total
# time limit of its own, and its testing switches are global; tenacity takes a wait that is
# handed the attempt's outcome (so the server's Retry-After, or a plan's own retry_after,
# sets the wait), retries on returned answers as well as exceptions, and has the same API
# for the sync and async clients (Retrying, AsyncRetrying).
from tenacity import (
    AsyncRetrying,
    RetryCallState,
    Retrying,
    retry_if_exception_type,
    retry_if_result,
    stop_after_attempt,
)

from planner_client.errors import PlannerError, StreamError
from planner_client.models import FINISHED, Job, JobSummary, Map, PlanResult, StreamEvent

DEFAULT_URL = "http://127.0.0.1:8000"
RETRY_STATUSES = (429, 503)
API_KEY_ENV = "PLANNER_API_KEY"


def auth_headers(api_key: str | None) -> dict[str, str]:
    """The bearer header for ``api_key``, else for $PLANNER_API_KEY, else none."""
    key = api_key or os.environ.get(API_KEY_ENV)
    return {"Authorization": f"Bearer {key}"} if key else {}


# Longest wait on a silent event stream when the caller has a deadline.
DEADLINE_POLL_S = 2.0
# Failed re-openings of GET /v1/events in a row after which as_completed gives up.
FEED_RECONNECTS = 5
# A job feed silent this long is re-opened and the jobs still awaited are read once: an
# end whose event was lost (trimmed while away, or an outage as it was announced) is found.
RECHECK_S = 10.0
# submit_many's batches gather the plans that come due within this many seconds.
GATHER_S = 0.1
# Longest wait for a byte of a feed: under the server's 15 s keep-alive pings, so that a
# silent feed's read times out and the clock is looked at.
MAX_SILENCE_S = 10.0
# as_completed's feed sends each job whole as it ends: no read of its own per job.
FEED_PARAMS = {"with_jobs": "true"}
# Ids one ``GET /v1/jobs?id=...`` may name (the service's bound).
LISTED_IDS = 100


def remaining(deadline: float) -> float:
    return deadline - time.monotonic()


def request_body(map: dict | Map, algorithm: str | None = None, search: str | None = None,
                 settings: dict | None = None, progress_path: bool = False) -> dict:
    """The service's PlanRequest; ``map`` may be a ``Map``, a map's JSON, or a whole request
    (it has a "map" key)."""
    if isinstance(map, Map):
        map = map.to_dict()
    body = dict(map) if "map" in map else {"map": map}
    for key, value in (("algorithm", algorithm), ("search", search)):
        if value is not None:
            body[key] = value
    if settings:
        body["settings"] = {**body.get("settings", {}), **settings}
    if progress_path:
        body["progress_path"] = True
    return body


def raise_for_problem(response: httpx.Response) -> None:
    if response.status_code < 400:
        return
    try:
        problem = response.json()
    except ValueError:
        problem = {}
    if not isinstance(problem, dict):
        problem = {}
    raise PlannerError(response.status_code, problem.get("code", "HTTP_ERROR"),
                       problem.get("detail", response.text[:500]), problem)


def server_wait(response: httpx.Response) -> float | None:
    """The seconds the server says to wait: its problem's ``retry_after`` (to the
    millisecond), else the Retry-After header (whole seconds), else None."""
    if "json" in response.headers.get("content-type", ""):
        try:
            precise = response.json().get("retry_after")
        except (ValueError, AttributeError, httpx.ResponseNotRead):
            precise = None
        if isinstance(precise, int | float) and precise >= 0:
            return float(precise)
    header = response.headers.get("retry-after", "")
    return float(header) if header.isdigit() else None


def _busy(response: httpx.Response) -> bool:
    return response.status_code in RETRY_STATUSES


class _Busy(Exception):
    """A busy answer (429, 503) met while opening an event stream, to be waited out."""

    def __init__(self, response: httpx.Response) -> None:
        super().__init__(f"{response.status_code} on opening the event stream")
        self.response = response


class _EndedEarly(Exception):
    """The server closed a job's event stream before its final event."""


class _Backoff:
    """tenacity's wait: the server's wait (server_wait) if the attempt got a busy answer
    (returned, or raised as _Busy), at least ``backoff``; else ``backoff`` doubling with
    each failure in a row; a stream the server closed cleanly is resumed at once (the line
    is fine). Never more than ``most``."""

    def __init__(self, backoff: float, most: float) -> None:
        self.backoff, self.most = backoff, most

    def __call__(self, state: RetryCallState) -> float:
        error = state.outcome.exception()
        if isinstance(error, _EndedEarly):
            return 0.0
        response = error.response if isinstance(error, _Busy) else (
            None if error else state.outcome.result())
        wait = None if response is None else server_wait(response)
        if wait is None:
            return min(self.most, self.backoff * 2 ** (state.attempt_number - 1))
        # The server's estimate, but not below the backoff: a slot estimated to free in
        # milliseconds may not (a long job holds it), and a client's few retries would all
        # be spent before it does.
        return min(self.most, max(wait, self.backoff))


def _last_answer(state: RetryCallState) -> httpx.Response:
    """The retries are spent: the last answer is the caller's, raised as its problem."""
    return state.outcome.result()


def _feed_gives_up(state: RetryCallState) -> bool:
    """as_completed stops re-opening the feed after FEED_RECONNECTS failures in a row ending
    in a dropped connection; busy answers are waited out until its deadline."""
    return (not isinstance(state.outcome.exception(), _Busy)
            and state.attempt_number > FEED_RECONNECTS)


def _feed_dropped(state: RetryCallState) -> None:
    raise StreamError(f"the event feed dropped: {state.outcome.exception()}") \
        from state.outcome.exception()


def _event(sse: Any) -> StreamEvent:
    return StreamEvent(int(sse.id), sse.event, json.loads(sse.data))


def _item(item: dict) -> Job | PlannerError:
    """One answer of a batch: the queued job, or its problem as the error it would raise."""
    if item.get("job"):
        return Job.from_dict(item["job"])
    problem = item["problem"]
    return PlannerError(problem["status"], problem["code"], problem["detail"], problem)


def _settle(part: list[int], answer: dict, outcomes: list, due: dict[int, float],
            now: float) -> None:
    """Record a batch's answer to the plans ``part``: each one's outcome, and for each the
    queue refused for now, when it may go again (its own retry_after); the others are done."""
    for k, item in zip(part, answer["jobs"], strict=True):
        outcomes[k] = _item(item)
        if isinstance(outcomes[k], PlannerError) and outcomes[k].status in RETRY_STATUSES:
            due[k] = now + (item.get("retry_after") or 1.0)
        else:
            del due[k]


class _UntilDue:
    """tenacity's wait for submit_many: until the next refused plan may go again (its own
    retry_after), and GATHER_S more, so that the plans coming due meanwhile go in the same
    batch (each refused plan is due at its own slot, a few milliseconds apart: one request
    each would cost more than the queue's room, seconds of work, loses by waiting); never
    more than ``most``."""

    def __init__(self, due: dict[int, float], most: float) -> None:
        self.due, self.most = due, most

    def __call__(self, state: RetryCallState) -> float:
        return min(max(0.0, min(self.due.values()) - time.monotonic()) + GATHER_S, self.most)


def _ended(sse: Any, awaited: set[str]) -> tuple[str, Job | None] | None:
    """The job id of a ``GET /v1/events`` event, if it says one of the ``awaited`` jobs has
    ended, and the job, if the event carries it finished (a service asked ``with_jobs``)."""
    if sse.event != "ended":
        return None
    data = json.loads(sse.data)
    if data["id"] not in awaited:
        return None
    job = Job.from_dict(data["job"]) if data.get("job") else None
    return data["id"], job if job is not None and job.finished else None


def _unanswered(part: list[int], error: Exception, outcomes: list, due: dict) -> None:
    """A batch that got no answer (its retries spent, or the connection lost): each of its
    plans has the error as its outcome, and is not sent again (it may have been queued)."""
    if not isinstance(error, PlannerError):
        error = PlannerError(0, "NO_ANSWER", f"the batch got no answer ({error}); its plans "
                             "may or may not have been queued")
    for k in part:
        outcomes[k] = error
        del due[k]


def _parts(job_ids: list[str]) -> Iterator[list[str]]:
    for start in range(0, len(job_ids), LISTED_IDS):
        yield job_ids[start:start + LISTED_IDS]


def _to_read(part: list[str], answer: dict) -> list[str]:
    """The jobs of ``part`` to read whole after their listing's ``answer``: those it shows
    ended, and those it leaves out (a read tells a job no longer kept from one the listing
    missed); all of them if it lists a job not asked for (a service that ignores ``id``
    lists its newest jobs instead)."""
    status = {job["id"]: job["status"] for job in answer["jobs"]}
    if not status.keys() <= set(part):
        return part
    return [job_id for job_id in part if job_id not in status or status[job_id] in FINISHED]


def _stale_resume(response: httpx.Response) -> bool:
    """A feed resumption refused because the id is past the feed's end: the feed was
    dropped and began again (a restarted store), so the stream starts afresh."""
    return response.status_code == 422 and b"Last-Event-ID" in response.content


def _gone(ids: list[str]) -> PlannerError:
    return PlannerError(404, "JOB_NOT_FOUND", f"{len(ids)} of the jobs are no longer kept "
                        f"(finished longer ago than the retention time, or unknown): "
                        f"{', '.join(ids[:5])}{' ...' if len(ids) > 5 else ''}")


class _Policies:
    """The retries both clients make, as tenacity's arguments: each retried call or stream
    gets a Retrying (AsyncRetrying) of its own, since a run's state is kept in it."""

    retries: int
    backoff: float
    max_retry_wait: float

    def _calls(self) -> dict[str, Any]:
        """A request: its 429 and 503 answers are sent again, ``retries`` times at most."""
        return {"retry": retry_if_result(_busy), "stop": stop_after_attempt(self.retries + 1),
                "wait": _Backoff(self.backoff, self.max_retry_wait),
                "retry_error_callback": _last_answer}

    def _reconnects(self, job_id: str, reconnects: int) -> dict[str, Any]:
        """A job's event stream: re-opened after a dropped connection or an early end, at
        most ``reconnects`` times in a row (an event that gets through ends the row)."""
        def give_up(state: RetryCallState) -> None:
            error = state.outcome.exception()
            what = "ended early" if isinstance(error, _EndedEarly) else f"dropped: {error}"
            raise StreamError(f"event stream of job {job_id} {what}") from error

        return {"retry": retry_if_exception_type((httpx.TransportError, _EndedEarly)),
                "stop": stop_after_attempt(reconnects + 1),
                "wait": _Backoff(self.backoff, self.max_retry_wait),
                "retry_error_callback": give_up}

    def _feed(self) -> dict[str, Any]:
        """as_completed's ``GET /v1/events``: re-opened after a busy answer or a dropped
        connection (see _feed_gives_up)."""
        return {"retry": retry_if_exception_type((httpx.TransportError, _Busy)),
                "stop": _feed_gives_up, "wait": _Backoff(self.backoff, self.max_retry_wait),
                "retry_error_callback": _feed_dropped}

    def _rounds(self, due: dict[int, float], deadline: float | None) -> dict[str, Any]:
        """submit_many's rounds (each returns ``due``, the plans left): another while the
        queue refused some, once the first of them is due, unless that is past the
        deadline; then the refused plans keep their 429 as their outcome."""
        return {"retry": retry_if_result(bool),
                "stop": lambda state: deadline is not None and min(due.values()) > deadline,
                "wait": _UntilDue(due, self.max_retry_wait),
                "retry_error_callback": lambda state: None}


class PlannerClient(_Policies):
    """Blocking client. Retries 429 and 503 answers (waiting what the server says, to the
    millisecond if its problem says, at least ``backoff`` and at most ``max_retry_wait``
    seconds a time) ``retries`` times. ``api_key`` defaults to
    $PLANNER_API_KEY."""

    def __init__(self, base_url: str = DEFAULT_URL, *, api_key: str | None = None,
                 timeout: float = 60.0, retries: int = 3, backoff: float = 0.5,
                 max_retry_wait: float = 30.0,
                 transport: httpx.BaseTransport | None = None) -> None:
        self._http = httpx.Client(base_url=base_url, timeout=timeout, transport=transport,
                                  headers=auth_headers(api_key))
        self.retries, self.backoff, self.max_retry_wait = retries, backoff, max_retry_wait

    def __enter__(self) -> PlannerClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def _call(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        response = Retrying(**self._calls())(self._http.request, method, path, **kwargs)
        raise_for_problem(response)
        return response

    def plan(self, map: dict | Map, **options: Any) -> PlanResult:
        """Plan synchronously (``POST /v1/plan``); options: algorithm, search, settings."""
        return PlanResult.from_dict(self._call("POST", "/v1/plan",
                                               json=request_body(map, **options)).json())

    def submit(self, map: dict | Map, **options: Any) -> Job:
        """Queue a job (``POST /v1/jobs``); options as for ``plan`` plus progress_path."""
        return Job.from_dict(self._call("POST", "/v1/jobs",
                                        json=request_body(map, **options)).json())

    def get(self, job_id: str) -> Job:
        return Job.from_dict(self._call("GET", f"/v1/jobs/{job_id}").json())

    def summaries(self, job_ids: Iterable[str]) -> list[JobSummary]:
        """The state of each of the jobs (``GET /v1/jobs?id=...``, a hundred a request), in
        the order given; those no longer kept are left out."""
        return [JobSummary.from_dict(job) for part in _parts(list(job_ids))
                for job in self._call("GET", "/v1/jobs", params={"id": part}).json()["jobs"]]

    def cancel(self, job_id: str) -> Job:
        return Job.from_dict(self._call("DELETE", f"/v1/jobs/{job_id}").json())

    def algorithms(self) -> dict:
        return self._call("GET", "/v1/algorithms").json()

    def wait(self, job_id: str, timeout: float | None = None) -> Job:
        """Follow the job's event stream to its end and return the finished job; raise
        TimeoutError once ``timeout`` seconds have passed, whether or not events come."""
        for _ in self.stream(job_id, timeout=timeout):
            pass
        return self.get(job_id)

    def submit_many(self, requests: Iterable[dict | Map], *, batch_size: int = 100,
                    timeout: float | None = None,
                    **options: Any) -> list[Job | PlannerError]:
        """Queue many plans (``POST /v1/jobs/batch``, ``batch_size`` a request): per request,
        in order, its queued job (a summary: no request or result yet) or the PlannerError
        it met. A plan the queue refused is sent again once its own ``retry_after`` has
        passed, until ``timeout`` seconds (None: no end). A batch that got no answer gives
        each of its plans that error (code NO_ANSWER if the connection failed: such a plan
        may have been queued); the other batches' outcomes are kept."""
        bodies = [request_body(r, **options) for r in requests]
        outcomes: list[Job | PlannerError | None] = [None] * len(bodies)
        deadline = None if timeout is None else time.monotonic() + timeout
        due = dict.fromkeys(range(len(bodies)), 0.0)  # when each pending plan may go again

        def send_due() -> dict[int, float]:
            ready = sorted(k for k, at in due.items() if at <= time.monotonic())
            for start in range(0, len(ready), batch_size):
                part = ready[start:start + batch_size]
                try:
                    answer = self._call("POST", "/v1/jobs/batch",
                                        json={"jobs": [bodies[k] for k in part]}).json()
                except (PlannerError, httpx.TransportError) as exc:
                    _unanswered(part, exc, outcomes, due)
                    continue
                _settle(part, answer, outcomes, due, time.monotonic())
            return due

        Retrying(**self._rounds(due, deadline))(send_due)
        return outcomes

    def as_completed(self, job_ids: Iterable[str], *, timeout: float | None = None,
                     recheck_s: float = RECHECK_S) -> Iterator[Job]:
        """Yield each of the jobs, finished, as it ends (``GET /v1/events``: one stream for
        them all, resumed after a dropped connection). When the stream starts, and every
        ``recheck_s`` seconds in which none of the jobs ended, the jobs still awaited are
        looked at (a hundred a listing, the ended ones then read whole), so that an end
        whose event was lost is found too. Raise TimeoutError
        past ``timeout`` seconds; once the others are yielded, PlannerError (404
        JOB_NOT_FOUND) if some jobs are no longer kept."""
        if recheck_s <= 0:
            raise ValueError("recheck_s must be positive")
        left, gone = set(job_ids), []
        deadline = None if timeout is None else time.monotonic() + timeout
        last, checked = None, -math.inf
        for attempt in Retrying(**self._feed()):
            with attempt:
                while left:  # each pass opens the feed; re-opening an idle one is no failure
                    if deadline is not None and remaining(deadline) <= 0:
                        raise TimeoutError(f"{len(left)} jobs did not finish within {timeout} s")
                    headers = {} if last is None else {"Last-Event-ID": str(last)}
                    read = min(recheck_s, MAX_SILENCE_S)
                    if deadline is not None:
                        read = max(0.01, min(read, remaining(deadline)))
                    try:
                        with connect_sse(self._http, "GET", "/v1/events", headers=headers,
                                         params=FEED_PARAMS,
                                         timeout=httpx.Timeout(None, connect=10,
                                                               read=read)) as s:
                            if s.response.status_code >= 400:
                                s.response.read()
                                if last is not None and _stale_resume(s.response):
                                    last = None
                                    continue
                                if _busy(s.response):
                                    raise _Busy(s.response)
                                raise_for_problem(s.response)
                            # The stream is open: a job that ends from now on is in it; one
                            # that ended before, or whose event was lost, is found by reading.
                            if last is None or time.monotonic() - checked >= recheck_s:
                                yield from self._finished(sorted(left), left, gone)
                                checked = time.monotonic()
                            for sse in s.iter_sse():
                                last = int(sse.id)
                                attempt.retry_state.attempt_number = 1  # the row of failures ends
                                if (ended := _ended(sse, left)) is not None:
                                    yield from self._finished([ended[0]], left, gone,
                                                              ended[1])
                                    checked = time.monotonic()
                                if not left or time.monotonic() - checked >= recheck_s or (
                                        deadline is not None and remaining(deadline) <= 0):
                                    break
                    except httpx.ReadTimeout:
                        pass  # idle up to the read timeout: re-open, resuming after ``last``
        if gone:
            raise _gone(gone)

    def _finished(self, job_ids: list[str], left: set[str], gone: list[str],
                  known: Job | None = None) -> Iterator[Job]:
        """Those of ``job_ids`` that have ended, read and taken out of ``left``; those no
        longer kept go to ``gone``. Many jobs are looked at in one listing a hundred, and
        only those it shows ended (or leaves out) read whole; ``known``, a job that ended
        as its event came, is not read again. A read the service refuses
        for now (429, 503, after the retries) ends the reading: the jobs not read yet are
        read next time."""
        if known is not None:
            left.discard(known.id)
            yield known
            return
        for part in _parts(job_ids):
            if len(part) > 1:
                try:
                    answer = self._call("GET", "/v1/jobs", params={"id": part}).json()
                except PlannerError as exc:
                    if exc.status in RETRY_STATUSES:
                        return
                    raise
                part = _to_read(part, answer)
            for job_id in part:
                try:
                    job = self.get(job_id)
                except PlannerError as exc:
                    if exc.status in RETRY_STATUSES:
                        return  # busy: the rest wait for the next reading
                    if exc.status != 404:
                        raise
                    left.discard(job_id)
                    gone.append(job_id)
                    continue
                if job.finished:
                    left.discard(job_id)
                    yield job

    def stream(self, job_id: str, last_event_id: int | None = None,
               reconnects: int = 5, *, timeout: float | None = None) -> Iterator[StreamEvent]:
        """Yield the job's events to its final one; a dropped connection resumes where it
        left off (``Last-Event-ID``), at most ``reconnects`` times in a row. Past
        ``timeout`` seconds, raise TimeoutError, whether or not events are coming."""
        deadline = None if timeout is None else time.monotonic() + timeout
        last = last_event_id
        for attempt in Retrying(**self._reconnects(job_id, reconnects)):
            with attempt:
                while True:  # each pass opens the stream; re-arming an idle one is no failure
                    if deadline is not None and remaining(deadline) <= 0:
                        raise TimeoutError(f"job {job_id} did not finish within {timeout} s")
                    headers = {} if last is None else {"Last-Event-ID": str(last)}
                    # With a deadline, the read timeout stays within it: an idle stream is
                    # re-opened every few seconds (resuming after ``last``) until the deadline.
                    read = None if deadline is None else min(DEADLINE_POLL_S,
                                                             remaining(deadline))
                    try:
                        with connect_sse(self._http, "GET", f"/v1/jobs/{job_id}/events",
                                         headers=headers,
                                         timeout=httpx.Timeout(None, connect=10,
                                                               read=read)) as s:
                            if s.response.status_code >= 400:
                                s.response.read()
                                raise_for_problem(s.response)
                            for sse in s.iter_sse():
                                event = _event(sse)
                                last = event.id
                                attempt.retry_state.attempt_number = 1  # the row of failures ends
                                yield event
                                if event.final:
                                    return
                                if read is not None and remaining(deadline) < read:
                                    break  # re-arm with a read timeout within the deadline
                            else:
                                raise _EndedEarly
                    except httpx.ReadTimeout:
                        if deadline is None:
                            raise


class AsyncPlannerClient(_Policies):
    """The same API for asyncio code."""

    def __init__(self, base_url: str = DEFAULT_URL, *, api_key: str | None = None,
                 timeout: float = 60.0, retries: int = 3, backoff: float = 0.5,
                 max_retry_wait: float = 30.0,
                 transport: httpx.AsyncBaseTransport | None = None) -> None:
        self._http = httpx.AsyncClient(base_url=base_url, timeout=timeout, transport=transport,
                                       headers=auth_headers(api_key))
        self.retries, self.backoff, self.max_retry_wait = retries, backoff, max_retry_wait

    async def __aenter__(self) -> AsyncPlannerClient:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    async def _call(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        response = await AsyncRetrying(**self._calls())(self._http.request, method, path,
                                                        **kwargs)
        raise_for_problem(response)
        return response

    async def plan(self, map: dict | Map, **options: Any) -> PlanResult:
        response = await self._call("POST", "/v1/plan", json=request_body(map, **options))
        return PlanResult.from_dict(response.json())

    async def submit(self, map: dict | Map, **options: Any) -> Job:
        response = await self._call("POST", "/v1/jobs", json=request_body(map, **options))
        return Job.from_dict(response.json())

    async def get(self, job_id: str) -> Job:
        return Job.from_dict((await self._call("GET", f"/v1/jobs/{job_id}")).json())

    async def summaries(self, job_ids: Iterable[str]) -> list[JobSummary]:
        """As PlannerClient.summaries."""
        return [JobSummary.from_dict(job) for part in _parts(list(job_ids))
                for job in (await self._call("GET", "/v1/jobs",
                                             params={"id": part})).json()["jobs"]]

    async def cancel(self, job_id: str) -> Job:
        return Job.from_dict((await self._call("DELETE", f"/v1/jobs/{job_id}")).json())

    async def algorithms(self) -> dict:
        return (await self._call("GET", "/v1/algorithms")).json()

    async def wait(self, job_id: str, timeout: float | None = None) -> Job:
        """As PlannerClient.wait."""
        async for _ in self.stream(job_id, timeout=timeout):
            pass
        return await self.get(job_id)

    async def submit_many(self, requests: Iterable[dict | Map], *, batch_size: int = 100,
                          timeout: float | None = None,
                          **options: Any) -> list[Job | PlannerError]:
        """As PlannerClient.submit_many."""
        bodies = [request_body(r, **options) for r in requests]
        outcomes: list[Job | PlannerError | None] = [None] * len(bodies)
        deadline = None if timeout is None else time.monotonic() + timeout
        due = dict.fromkeys(range(len(bodies)), 0.0)

        async def send_due() -> dict[int, float]:
            ready = sorted(k for k, at in due.items() if at <= time.monotonic())
            for start in range(0, len(ready), batch_size):
                part = ready[start:start + batch_size]
                try:
                    answer = (await self._call("POST", "/v1/jobs/batch",
                                               json={"jobs": [bodies[k] for k in part]})).json()
                except (PlannerError, httpx.TransportError) as exc:
                    _unanswered(part, exc, outcomes, due)
                    continue
                _settle(part, answer, outcomes, due, time.monotonic())
            return due

        await AsyncRetrying(**self._rounds(due, deadline))(send_due)
        return outcomes

    async def as_completed(self, job_ids: Iterable[str], *, timeout: float | None = None,
                           recheck_s: float = RECHECK_S) -> AsyncIterator[Job]:
        """As PlannerClient.as_completed."""
        if recheck_s <= 0:
            raise ValueError("recheck_s must be positive")
        left, gone = set(job_ids), []
        deadline = None if timeout is None else time.monotonic() + timeout
        last, checked = None, -math.inf
        async for attempt in AsyncRetrying(**self._feed()):
            with attempt:
                while left:
                    if deadline is not None and remaining(deadline) <= 0:
                        raise TimeoutError(f"{len(left)} jobs did not finish within {timeout} s")
                    headers = {} if last is None else {"Last-Event-ID": str(last)}
                    async with aconnect_sse(self._http, "GET", "/v1/events", headers=headers,
                                            params=FEED_PARAMS,
                                            timeout=httpx.Timeout(None, connect=10)) as s:
                        if s.response.status_code >= 400:
                            await s.response.aread()
                            if last is not None and _stale_resume(s.response):
                                last = None
                                continue
                            if _busy(s.response):
                                raise _Busy(s.response)
                            raise_for_problem(s.response)
                        if last is None or time.monotonic() - checked >= recheck_s:
                            async for job in self._finished(sorted(left), left, gone):
                                yield job
                            checked = time.monotonic()
                        events = s.aiter_sse()
                        while left:
                            # The wait ends at the next recheck or the deadline (in this
                            # task, so the stream closes with its context).
                            wait = recheck_s - (time.monotonic() - checked)
                            if deadline is not None:
                                wait = min(wait, remaining(deadline))
                            try:
                                async with asyncio.timeout(max(wait, 0.0)):
                                    sse = await anext(events)
                            except StopAsyncIteration:
                                break
                            except TimeoutError:
                                if deadline is not None and remaining(deadline) <= 0:
                                    raise TimeoutError(f"{len(left)} jobs did not finish "
                                                       f"within {timeout} s") from None
                                break  # time to read the jobs again: re-open, then read
                            last = int(sse.id)
                            attempt.retry_state.attempt_number = 1  # the row of failures ends
                            if (ended := _ended(sse, left)) is not None:
                                async for job in self._finished([ended[0]], left, gone,
                                                                ended[1]):
                                    yield job
                                checked = time.monotonic()
        if gone:
            raise _gone(gone)

    async def _finished(self, job_ids: list[str], left: set[str], gone: list[str],
                        known: Job | None = None) -> AsyncIterator[Job]:
        """As PlannerClient._finished."""
        if known is not None:
            left.discard(known.id)
            yield known
            return
        for part in _parts(job_ids):
            if len(part) > 1:
                try:
                    answer = (await self._call("GET", "/v1/jobs",
                                               params={"id": part})).json()
                except PlannerError as exc:
                    if exc.status in RETRY_STATUSES:
                        return
                    raise
                part = _to_read(part, answer)
            for job_id in part:
                try:
                    job = await self.get(job_id)
                except PlannerError as exc:
                    if exc.status in RETRY_STATUSES:
                        return
                    if exc.status != 404:
                        raise
                    left.discard(job_id)
                    gone.append(job_id)
                    continue
                if job.finished:
                    left.discard(job_id)
                    yield job

    async def stream(self, job_id: str, last_event_id: int | None = None,
                     reconnects: int = 5, *,
                     timeout: float | None = None) -> AsyncIterator[StreamEvent]:
        """As PlannerClient.stream, re-arming alike: with a deadline, an idle stream is
        re-opened every DEADLINE_POLL_S seconds (resuming after the last event) until it."""
        deadline = None if timeout is None else time.monotonic() + timeout
        last = last_event_id
        async for attempt in AsyncRetrying(**self._reconnects(job_id, reconnects)):
            with attempt:
                while True:
                    if deadline is not None and remaining(deadline) <= 0:
                        raise TimeoutError(f"job {job_id} did not finish within {timeout} s")
                    headers = {} if last is None else {"Last-Event-ID": str(last)}
                    read = None if deadline is None else min(DEADLINE_POLL_S,
                                                             remaining(deadline))
                    try:
                        async with aconnect_sse(self._http, "GET",
                                                f"/v1/jobs/{job_id}/events", headers=headers,
                                                timeout=httpx.Timeout(None, connect=10,
                                                                      read=read)) as s:
                            if s.response.status_code >= 400:
                                await s.response.aread()
                                raise_for_problem(s.response)
                            async for sse in s.aiter_sse():
                                event = _event(sse)
                                last = event.id
                                attempt.retry_state.attempt_number = 1  # the row of failures ends
                                yield event
                                if event.final:
                                    return
                                if read is not None and remaining(deadline) < read:
                                    break
                            else:
                                raise _EndedEarly
                    except httpx.ReadTimeout:
                        if deadline is None:
                            raise
