"""A dependency-free progress bar on stderr for the experiment runs."""

from __future__ import annotations

import sys
import time


class Bar:
    def __init__(self, total: int, label: str, width: int = 30) -> None:
        self.total, self.label, self.width = total, label, width
        self.done = 0
        self.t0 = time.perf_counter()

    def step(self, note: str = "") -> None:
        self.done += 1
        filled = int(self.width * self.done / max(1, self.total))
        elapsed = time.perf_counter() - self.t0
        sys.stderr.write(f"\r{self.label} [{'#' * filled}{'-' * (self.width - filled)}] "
                         f"{self.done}/{self.total} {elapsed:6.1f}s {note:<24}")
        if self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()
