"""Property tests on random maps: feasibility verdicts hold up, seeded plans repeat."""

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from planner import Map, MapError, plan


def dense_clearance(path: np.ndarray, obstacles: np.ndarray, per_segment: int = 64) -> float:
    """Minimum rim distance over points sampled densely along every segment."""
    t = np.linspace(0.0, 1.0, per_segment)[None, :, None]
    pts = (path[:-1, None] + t * (path[1:, None] - path[:-1, None])).reshape(-1, 2)
    d = np.hypot(pts[:, None, 0] - obstacles[:, 0], pts[:, None, 1] - obstacles[:, 1])
    return float((d - obstacles[:, 2]).min())


def rounding(path: np.ndarray, scale: float) -> float:
    """Slack for the independent check, which recomputes points along each segment."""
    return 1e-12 * (float(np.abs(path).max()) + scale)


@st.composite
def random_maps(draw):
    w = draw(st.floats(1.0, 1e4))
    h = w * draw(st.floats(0.2, 5.0))
    x0, y0 = draw(st.floats(-1e4, 1e4)), draw(st.floats(-1e4, 1e4))
    unit = st.floats(0.0, 1.0)
    start = [x0 + draw(unit) * w, y0 + draw(unit) * h]
    goal = [x0 + draw(unit) * w, y0 + draw(unit) * h]
    n = draw(st.integers(0, 12))
    scale = min(w, h)
    obstacles = [{"x": x0 + draw(unit) * w, "y": y0 + draw(unit) * h,
                  "r": draw(st.floats(0.01, 0.2)) * scale} for _ in range(n)]
    return {"bounds": {"x_min": x0, "x_max": x0 + w, "y_min": y0, "y_max": y0 + h},
            "start": start, "goal": goal, "obstacles": obstacles,
            "robot_radius": draw(st.floats(0.0, 0.02)) * scale}


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_maps(), search=st.sampled_from(["1d", "2d"]), seed=st.integers(0, 2**32))
def test_feasible_verdict_survives_an_independent_dense_check_and_repeats(m, search, seed):
    try:
        Map.from_dict(m).validate()
    except MapError:
        assume(False)
    s = {"search": search, "population": 20, "iterations": 25, "seed": seed}
    r = plan(m, s)
    path = np.array(r.path)
    b = m["bounds"]
    inflated = Map.from_dict(m).inflated
    scale = Map.from_dict(m).scale
    inside = (np.all(path[:, 0] >= b["x_min"]) and np.all(path[:, 0] <= b["x_max"])
              and np.all(path[:, 1] >= b["y_min"]) and np.all(path[:, 1] <= b["y_max"]))
    clear = not len(inflated) or dense_clearance(path, inflated) >= -rounding(path, scale)
    if r.feasible:
        assert inside and clear
        if r.optimality.status == "exact":  # no clear path beats the exact shortest
            assert r.length >= r.optimality.shortest_length * (1 - 1e-9)
    else:
        # Dense points may miss a shallow cut that the exact check saw, never the reverse.
        assert not inside or r.metrics.min_clearance < 0
    assert np.array_equal(plan(m, s).path, r.path)
