"""The map model: bounds, circular obstacles, start, goal, robot radius; validation and scaling."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Map numbers beyond this magnitude overflow the squared lengths and curvatures (1e150 did).
MAX_COORDINATE = 1e100
# A span below this (or below RESOLUTION of its coordinates) has no room to plan in.
MIN_SPAN = 1e-100
RESOLUTION = 1e-9


class MapError(ValueError):
    """A map that cannot have a path; ``code`` is a stable name a client can branch on."""

    def __init__(self, code: str, message: str, location: tuple[str | int, ...] = ()) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.location = location


@dataclass(frozen=True)
class Map:
    """A rectangular field with static circular obstacles (Assumptions 1-2 of the paper).

    ``bounds`` is (x_min, x_max, y_min, y_max); ``obstacles`` has one row (x, y, r) per disc.
    """

    bounds: tuple[float, float, float, float]
    start: np.ndarray
    goal: np.ndarray
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    robot_radius: float = 0.0

    @classmethod
    def from_dict(cls, data: dict) -> Map:
        """Build from the contract's MapModel shape (``bounds`` a dict, obstacles dicts)."""
        b = data["bounds"]
        obstacles = np.array(
            [[o["x"], o["y"], o["r"]] for o in data.get("obstacles", [])], float
        ).reshape(-1, 3)
        return cls(
            bounds=(float(b["x_min"]), float(b["x_max"]), float(b["y_min"]), float(b["y_max"])),
            start=np.asarray(data["start"], float),
            goal=np.asarray(data["goal"], float),
            obstacles=obstacles,
            robot_radius=float(data.get("robot_radius", 0.0)),
        )

    @property
    def inflated(self) -> np.ndarray:
        """Obstacles with the robot radius added to each radius (Assumption 2)."""
        out = self.obstacles.copy()
        out[:, 2] += self.robot_radius
        return out

    @property
    def scale(self) -> float:
        x_min, x_max, y_min, y_max = self.bounds
        return max(x_max - x_min, y_max - y_min)

    @property
    def origin(self) -> np.ndarray:
        x_min, _, y_min, _ = self.bounds
        return np.array([x_min, y_min])

    def validate(self) -> None:
        """Raise MapError for a map on which no path can exist."""
        values = np.concatenate([self.bounds, self.start, self.goal, self.obstacles.ravel(),
                                 [self.robot_radius]])
        if not np.all(np.isfinite(values)):
            raise MapError("INVALID_MAP", "map holds a NaN or infinite number")
        if np.any(np.abs(values) > MAX_COORDINATE):
            raise MapError("INVALID_MAP", f"map holds a number beyond +-{MAX_COORDINATE:g}; "
                           "choose a unit closer to the map's size")
        x_min, x_max, y_min, y_max = self.bounds
        if not (x_max > x_min and y_max > y_min):
            raise MapError("INVALID_MAP", "bounds are empty or inverted", ("bounds",))
        for axis, lo, hi in (("x", x_min, x_max), ("y", y_min, y_max)):
            floor = max(MIN_SPAN, RESOLUTION * max(abs(lo), abs(hi)))
            if hi - lo < floor:
                raise MapError("INVALID_MAP",
                               f"bounds {axis}_min..{axis}_max span {hi - lo:g}, too small to "
                               f"plan in (at least {floor:g} at these coordinates)",
                               ("bounds", f"{axis}_max"))
        if self.robot_radius < 0:
            raise MapError("INVALID_MAP", "robot_radius is negative", ("robot_radius",))
        if np.any(self.obstacles[:, 2] <= 0):
            i = int(np.argmax(self.obstacles[:, 2] <= 0))
            raise MapError("INVALID_MAP", f"obstacle {i} has a radius <= 0", ("obstacles", i, "r"))
        for name, point in (("start", self.start), ("goal", self.goal)):
            if not (x_min <= point[0] <= x_max and y_min <= point[1] <= y_max):
                raise MapError(f"{name.upper()}_OUTSIDE_MAP",
                               f"{name} {point.tolist()} lies outside the bounds", (name,))
            inside = self.inside_obstacles(point)
            if inside.size:
                i = int(inside[0])
                raise MapError(
                    f"{name.upper()}_OCCUPIED",
                    f"{name} {point.tolist()} lies inside obstacle {i} "
                    f"(inflated by robot_radius {self.robot_radius})",
                    (name,),
                )
        if np.allclose(self.start, self.goal, rtol=0.0, atol=1e-9 * self.scale):
            raise MapError("INVALID_MAP", "start and goal are the same point", ("goal",))

    def inside_obstacles(self, point: np.ndarray) -> np.ndarray:
        """Indices of the inflated obstacles whose interior holds ``point``."""
        inf = self.inflated
        d = np.hypot(inf[:, 0] - point[0], inf[:, 1] - point[1])
        return np.flatnonzero(d < inf[:, 2])

    def normalized(self) -> Map:
        """The same map scaled so that the bounds' longer side is 1 and x_min, y_min is 0.

        The optimiser works in these units so that its constants (penalty, tolerances)
        mean the same on a 1 m cell and on a 10 km field.
        """
        s, o = self.scale, self.origin
        x_min, x_max, y_min, y_max = self.bounds
        obstacles = self.obstacles.copy()
        obstacles[:, :2] = (obstacles[:, :2] - o) / s
        obstacles[:, 2] /= s
        return Map(
            bounds=(0.0, (x_max - x_min) / s, 0.0, (y_max - y_min) / s),
            start=(self.start - o) / s,
            goal=(self.goal - o) / s,
            obstacles=obstacles,
            robot_radius=self.robot_radius / s,
        )
