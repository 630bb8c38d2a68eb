"""Map builders shared by tests and benchmarks."""


def field_map(obstacles=(), start=(20.0, 80.0), goal=(80.0, 20.0), robot_radius=0.5,
              bounds=(0.0, 100.0, 0.0, 100.0)) -> dict:
    """A map in the contract's JSON shape (MapModel); the defaults are the paper's case 1 field."""
    x_min, x_max, y_min, y_max = bounds
    return {
        "bounds": {"x_min": x_min, "x_max": x_max, "y_min": y_min, "y_max": y_max},
        "start": [float(v) for v in start],
        "goal": [float(v) for v in goal],
        "obstacles": [{"x": x, "y": y, "r": r} for x, y, r in obstacles],
        "robot_radius": robot_radius,
    }


CASE1_OBSTACLES = [(50, 50, 10), (35, 60, 6), (65, 38, 7)]
