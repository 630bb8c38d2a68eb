"""The planner's one error for a map that cannot have a path: a stable code and where."""

from __future__ import annotations


class MapError(ValueError):
    """A map that cannot have a path; ``code`` is a stable name a client can branch on and
    ``location`` the path to the offending field inside the map, e.g. ("obstacles", 3)."""

    def __init__(self, code: str, message: str, location: tuple[str | int, ...] = ()) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.location = location
