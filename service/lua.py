"""The shared mode's Lua scripts, read from the .lua files of the package that runs them."""

from __future__ import annotations

from importlib.resources import files


def script(*parts: str) -> str:
    """The script made of ``parts`` in order, each ``"package/name"`` for the file
    service/<package>/lua/<name>.lua: a prelude or fragment comes before the parts that call
    what it defines. Each part starts on a line of its own."""
    return "".join("\n" + body(part) for part in parts)


def body(part: str) -> str:
    """A .lua file's text after its header comment (its lines up to the first blank one).

    The header documents the file for readers; leaving it out keeps each script's text,
    and so its SHA1 for EVALSHA, what it was when the scripts lived in Python strings."""
    package, name = part.split("/")
    path = files(f"service.{package}").joinpath("lua", f"{name}.lua")
    header, blank, rest = path.read_text(encoding="utf-8").partition("\n\n")
    if not blank or not all(line.startswith("--") for line in header.splitlines()):
        raise ValueError(f"{part}.lua must start with a header comment and a blank line")
    return rest
