"""Process-level preparation for processes that run many plans (service workers, benchmarks)."""

from __future__ import annotations

import ctypes
import ctypes.util

import numpy as np

from planner import encoding, guidance, kernels, shortest, spatial
from planner.optimizers import base, gwo, gwo_woa, init, pso, woa
from planner.spatial import AllObstacles

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def tune_allocator(mmap_threshold: int = 256 << 20) -> bool:
    """Keep glibc from mmap-ing (and unmapping) every large numpy temporary.

    The decoder and the optimisers' updates build arrays of up to a few hundred kB per
    iteration; by default glibc serves those with fresh mmaps whose page faults cost more
    than the arithmetic on a sandboxed VM. Raising the thresholds keeps them on the reused
    heap. Returns False where the C library is not glibc, which changes nothing.
    """
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    ok = mallopt(_M_MMAP_THRESHOLD, mmap_threshold) == 1
    return ok and mallopt(_M_TRIM_THRESHOLD, 2 * mmap_threshold) == 1


def prepare_process() -> None:
    """Everything a long-running planning process does once before its first plan: tune the
    allocator, and compile the kernels or load them from numba's cache (NUMBA_CACHE_DIR if
    set, else next to the source if writable, else the user's cache directory)."""
    tune_allocator()
    kernels.warm_up(AllObstacles(np.array([[0.5, 0.5, 0.1]]), 0.01).grid)
    gwo.warm_up()
    woa.warm_up()
    pso.warm_up()
    gwo_woa.warm_up()
    base.warm_up()
    shortest.warm_up()
    guidance.warm_up()
    encoding.warm_up()
    spatial.warm_up()
    init.warm_up()
