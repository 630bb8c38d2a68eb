"""The shared mode's Lua files: each documents itself in a header, each is used, and the
loader sends the scripts without the headers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from service import lua

SERVICE = Path(__file__).resolve().parents[2] / "service"
FILES = sorted(SERVICE.glob("*/lua/*.lua"))
USERS = [SERVICE / "queue" / "redis_queue.py", SERVICE / "store" / "redis_store.py"]


def part(path: Path) -> str:
    return f"{path.parent.parent.name}/{path.stem}"


def test_there_are_lua_files_for_the_queue_and_the_store():
    assert {p.parent.parent.name for p in FILES} == {"queue", "store"}


@pytest.mark.parametrize("path", FILES, ids=part)
def test_each_file_starts_with_a_header_saying_its_keys_argv_and_return(path: Path):
    header = path.read_text().partition("\n\n")[0]
    if path.stem.endswith("_fn") or path.stem == "lines":
        assert "fragment" in header or "prelude" in header
        assert "Defines" in header
    else:
        for word in ("KEYS", "ARGV", "Returns:"):
            assert word in header, f"{path.name}'s header says nothing of {word}"


@pytest.mark.parametrize("path", FILES, ids=part)
def test_each_file_is_part_of_a_script(path: Path):
    used = set()
    for source in USERS:
        used |= set(re.findall(r'"(\w+/\w+)"', source.read_text()))
    assert part(path) in used


def test_a_script_is_its_parts_without_their_headers():
    from service.queue.redis_queue import PUT

    assert PUT.startswith("\nlocal waiting, lines")  # lines.lua's first statement
    assert "-- PUT:" not in PUT and "-- KEYS" not in PUT
    assert "local function keep_job" in PUT  # from the store's folder
    assert "-- service.queue.admission" in PUT  # a comment after the header stays


def test_a_file_without_a_header_is_refused(monkeypatch):
    class Fake:
        def joinpath(self, *names):
            return self

        def read_text(self, encoding):
            return "local x = 1\n\nreturn x\n"

    monkeypatch.setattr(lua, "files", lambda package: Fake())
    with pytest.raises(ValueError, match="header"):
        lua.script("queue/nothing")


def test_redis_compiles_every_script():
    # SCRIPT LOAD compiles without running: a syntax error in any file, or in how the
    # files are put together, fails here rather than on a node's first call.
    from service.queue import redis_queue
    from service.store import redis_store
    from tests.redis_help import redis_or_skip

    client = redis_or_skip()
    scripts = {f"{module.__name__}.{name}": getattr(module, name)
               for module, names in ((redis_queue, "PUT TAKE WITHDRAW DONE HAND_BACK KEEP BEAT "
                                                   "LIVE LOAD"),
                                     (redis_store, "ADD APPEND UPDATE END"))
               for name in names.split()}
    for name, text in scripts.items():
        assert client.script_load(text), name
