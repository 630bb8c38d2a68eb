"""The service's refusals as RFC 9457 problem documents with stable codes: the error body
of the JSON contract, written into a failed job as much as sent as an HTTP answer, so the
job layer uses it without knowing the web framework."""

from __future__ import annotations

import math

from service.schemas import FieldError, ProblemDetails
from service.store import StoreUnavailable

# Echoed texts (messages, locations) are cut to this many characters.
MAX_MSG = 200
# Seconds a client is told to wait after the shared store did not answer.
STORE_RETRY_AFTER_S = 2.0
SHUTDOWN_RETRY_AFTER = 5.0  # seconds, in every SHUTTING_DOWN answer and job error


def problem(status: int, code: str, detail: str, title: str | None = None,
            errors: list[FieldError] | None = None,
            retry_after: float | None = None) -> ProblemDetails:
    """A problem document whose title, unless given, is spelled from its code."""
    return ProblemDetails(title=title or code.replace("_", " ").capitalize(), status=status,
                          detail=detail, code=code, errors=errors,
                          retry_after=None if retry_after is None else round(retry_after, 3))


class ServiceError(Exception):
    """An answer other than success; ``code`` is what a client branches on."""

    def __init__(self, status: int, code: str, detail: str, *, title: str | None = None,
                 errors: list[FieldError] | None = None,
                 headers: dict[str, str] | None = None,
                 retry_after: float | None = None) -> None:
        super().__init__(detail)
        self.problem = problem(status, code, detail, title, errors, retry_after)
        # Seconds until a retry may succeed; HTTP's Retry-After counts whole ones.
        self.retry_after = retry_after
        if retry_after is not None:
            headers = {**(headers or {}), "Retry-After": str(max(1, math.ceil(retry_after)))}
        self.headers = headers


def store_unavailable(exc: StoreUnavailable) -> ServiceError:
    """The answer to a request the shared store could not serve."""
    return ServiceError(503, "STORE_UNAVAILABLE", str(exc), retry_after=STORE_RETRY_AFTER_S)
