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


# A job that runs for many seconds (ten million evaluations, a dozen seconds or more on
# the build machine), so that a test can watch it run, queue others behind it and cancel
# it: sized with room to spare, not by how fast the planner was when a test was written
# (200 x 10,000 once took about ten seconds; a faster kernel made it three).
LONG_JOB = {"population": 1000, "iterations": 10_000, "stall_iterations": 0}
