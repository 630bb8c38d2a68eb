"""Where the compiled kernels are cached: a read-only install caches them in NUMBA_CACHE_DIR
or the user's cache, and a second process loads the machine code instead of compiling it."""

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

# One small kernel: where numba writes a cache is decided per source file, the same for
# every kernel of it, so compiling all of them again (a minute and more) would show nothing
# more. That every kernel caches, and that a process started from a read-only install
# loads them all, tests/container shows on the image, whose kernels are compiled at build.
PROBE = """
import json
import numpy as np
from planner import kernels
X, W, b = np.ones((2, 3)), np.ones((3, 4)), np.zeros(4)
out = np.empty((2, 4))
kernels._decode(X, W, b, out)
stats = kernels._decode.stats
print(json.dumps({"file": kernels.__file__, "decoded": out.tolist(),
                  "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def read_only(root: Path) -> None:
    for path in [root, *root.rglob("*")]:
        mode = path.stat().st_mode
        path.chmod(mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def run(site: Path, cache: Path | None, home: Path) -> dict:
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("NUMBA_") and k != "XDG_CACHE_HOME"}
    env.update(PYTHONPATH=str(site), HOME=str(home))
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=home,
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


def test_read_only_install_caches_in_numba_cache_dir(install, tmp_path):
    cache, home = tmp_path / "cache", tmp_path / "home"
    home.mkdir()
    first = run(install, cache, home)
    assert Path(first["file"]).is_relative_to(install)
    assert first["misses"] == 1 and first["decoded"] == [[3.0] * 4] * 2
    assert list(cache.rglob("*.nbi")), "no index written to NUMBA_CACHE_DIR"
    assert not [p for p in install.rglob("*") if p.suffix in (".nbi", ".nbc")]
    second = run(install, cache, home)
    assert second["misses"] == 0 and second["hits"] == 1
    assert second["decoded"] == first["decoded"]


def test_without_numba_cache_dir_the_users_cache_serves(install, tmp_path):
    """No NUMBA_CACHE_DIR: a read-only tree falls back to the user's cache directory (a
    root user writes next to the source instead); either way the kernel runs."""
    home = tmp_path / "home"
    home.mkdir()
    r = run(install, None, home)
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
