"""Where the compiled kernels are cached: a read-only install still plans, and a second
process loads the machine code instead of compiling it."""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from numba import njit
from numba.core import caching

import planner
from planner import kernels

PROBE = """
import json, sys
from planner import kernels, plan
from planner.optimizers import gwo_woa, init
from planner.runtime import prepare_process
prepare_process()
entry = [kernels._fitness_of_positions, kernels._decode, kernels._segment_stats,
         kernels._path_metrics, kernels._segment_point_distance, gwo_woa._move, init._tent]
r = plan(json.loads(sys.argv[1]), {"population": 10, "iterations": 5, "seed": 3})
print(json.dumps({"file": kernels.__file__, "feasible": r.feasible, "length": r.length,
                  "hits": sum(sum(k.stats.cache_hits.values()) for k in entry),
                  "misses": sum(sum(k.stats.cache_misses.values()) for k in entry)}))
"""
# One small kernel: where numba writes a cache is decided per source file, the same for
# every kernel of it, so compiling all of them again (minutes) would show nothing more.
PROBE_ONE = """
import json, sys
import numpy as np
from planner import kernels
X, W, b = np.ones((2, 3)), np.ones((3, 4)), np.zeros(4)
out = np.empty((2, 4))
kernels._decode(X, W, b, out)
print(json.dumps({"file": kernels.__file__, "decoded": out.tolist(), "feasible": True}))
"""


def read_only(root: Path) -> None:
    for path in [root, *root.rglob("*")]:
        mode = path.stat().st_mode
        path.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def run(site: Path, cache: Path | None, home: Path, m: dict, probe: str = PROBE) -> dict:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("NUMBA_") and k != "XDG_CACHE_HOME"}
    env.update(PYTHONPATH=str(site), HOME=str(home))
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    out = subprocess.run([sys.executable, "-c", probe, json.dumps(m)], env=env, cwd=home,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.fixture
def install(tmp_path: Path) -> Path:
    """A copy of the planner package in a read-only directory, as a wheel installs it into
    a read-only site-packages (as root the write bits do not stop writes; the test then
    still shows that nothing is written there)."""
    site = tmp_path / "site"
    shutil.copytree(Path(planner.__file__).parent, site / "planner",
                    ignore=shutil.ignore_patterns("__pycache__"))
    read_only(site)
    yield site
    for path in [site, *site.rglob("*")]:
        if path.is_dir():
            path.chmod(0o755)


def test_read_only_install_caches_in_numba_cache_dir(install, tmp_path, case1_map):
    cache, home = tmp_path / "cache", tmp_path / "home"
    home.mkdir()
    first = run(install, cache, home, case1_map)
    assert Path(first["file"]).is_relative_to(install)
    assert first["misses"] > 0 and first["feasible"]
    assert list(cache.rglob("*.nbi")), "no index written to NUMBA_CACHE_DIR"
    assert not [p for p in install.rglob("*") if p.suffix in (".nbi", ".nbc")]
    second = run(install, cache, home, case1_map)
    assert second["misses"] == 0 and second["hits"] >= 7
    assert second["length"] == first["length"]


def test_without_numba_cache_dir_the_users_cache_serves(install, tmp_path, case1_map):
    """No NUMBA_CACHE_DIR: a read-only tree falls back to the user's cache directory (a
    root user writes next to the source instead); either way the kernel runs."""
    home = tmp_path / "home"
    home.mkdir()
    r = run(install, None, home, case1_map, PROBE_ONE)
    assert r["decoded"] == [[3.0] * 4] * 2
    written = list(home.rglob("*.nbi")) + list(install.rglob("*.nbi"))
    assert written


def test_no_writable_cache_anywhere_compiles_per_process(monkeypatch):
    """Where numba finds no cache location at all, caching is dropped, not the kernels."""
    def double(x):
        return 2 * x

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # older numba: _CacheImpl
    monkeypatch.setattr(impl, "_locator_classes", [])
    with pytest.raises(RuntimeError, match="no locator"):
        njit(cache=True)(double)
    assert kernels.compiled(double)(21) == 42
