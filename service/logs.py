"""Log set-up: text or one-JSON-object-a-line records, and a quiet accept-failure logger."""

from __future__ import annotations

import logging
import time

from pythonjsonlogger.json import JsonFormatter

TEXT_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def json_formatter() -> logging.Formatter:
    """One JSON object a line: level, logger, message, the record's extras (job id, client,
    status, ...) as fields of their own, the traceback if any, and the time in UTC."""
    return JsonFormatter("{levelname}{name}{message}", style="{", timestamp="time",
                         rename_fields={"levelname": "level", "name": "logger",
                                        "exc_info": "exception"},
                         json_default=str)


class EveryFewSeconds(logging.Filter):
    """Let one record through per ``interval_s`` for messages that start with ``prefix``,
    without its traceback, saying how many were held back: under file-descriptor exhaustion
    asyncio logs every failed accept with a traceback, megabytes a second."""

    def __init__(self, prefix: str, interval_s: float = 10.0) -> None:
        super().__init__()
        self.prefix, self.interval_s = prefix, interval_s
        self.last = -float("inf")
        self.held = 0

    def filter(self, record: logging.LogRecord) -> bool:
        if not str(record.msg).startswith(self.prefix):
            return True
        now = time.monotonic()
        if now - self.last < self.interval_s:
            self.held += 1
            return False
        record.msg = f"{record.msg} (the same failure {self.held} more times since last said)"
        record.args, record.exc_info, record.exc_text = None, None, None
        self.last, self.held = now, 0
        return True


def configure_logging(level: str, fmt: str) -> None:
    """Root handler in ``fmt`` ("text" or "json"); uvicorn's loggers go through it too."""
    handler = logging.StreamHandler()
    handler.setFormatter(json_formatter() if fmt == "json" else logging.Formatter(TEXT_FORMAT))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(level.upper())
    for name in ("uvicorn", "uvicorn.error", "uvicorn.access"):
        logging.getLogger(name).handlers[:] = []
        logging.getLogger(name).propagate = True
    logging.getLogger("asyncio").addFilter(EveryFewSeconds("socket.accept() out of system"))
