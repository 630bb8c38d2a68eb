"""Errors the client raises: the server's problem details, or a stream that could not resume."""

from __future__ import annotations


class PlannerError(Exception):
    """A 4xx/5xx answer; ``code`` is the server's stable code (START_OCCUPIED, QUEUE_FULL...)."""

    def __init__(self, status: int, code: str, detail: str, problem: dict | None = None) -> None:
        super().__init__(f"{status} {code}: {detail}")
        self.status = status
        self.code = code
        self.detail = detail
        self.problem = problem or {}

    @property
    def errors(self) -> list[dict]:
        """Per-field errors (``loc``, ``msg``, ``type``) when the server gave them."""
        return self.problem.get("errors", [])


class StreamError(Exception):
    """The event stream dropped more often than the client was allowed to reconnect."""
