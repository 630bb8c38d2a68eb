import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from planner import Map, MapError, plan
from tests.maps import field_map
from tests.unit.test_properties import dense_clearance, random_maps, rounding

FAST = {"population": 40, "iterations": 80, "seed": 3}


@pytest.mark.parametrize("search", ["1d", "2d"])
def test_no_obstacles_gives_the_straight_segment(search):
    r = plan(field_map(), {**FAST, "search": search, "iterations": 150})
    assert r.feasible
    assert r.length == pytest.approx(np.hypot(60, 60), rel=2e-3)
    assert r.path[0].tolist() == [20, 80] and r.path[-1].tolist() == [80, 20]
    assert r.metrics.min_clearance is None


@pytest.mark.parametrize("algorithm", ["gwo-woa", "gwo", "woa", "pso"])
def test_one_disc_straddling_the_line_is_passed_closely(algorithm):
    # A disc of radius 10 (+0.5 robot) on the line: the shortest detour is analytic.
    r = plan(field_map([(50, 50, 10)]), {"algorithm": algorithm, "population": 60,
                                         "iterations": 150, "seed": 1})
    R, d = 10.5, np.hypot(30, 30)
    shortest = 2 * np.sqrt(d**2 - R**2) + R * (np.pi - 2 * np.arccos(R / d))  # tangents + arc
    assert r.feasible
    assert r.metrics.min_clearance >= 0
    assert shortest <= r.length < shortest * 1.02


def test_result_has_the_contract_fields(case1_map):
    r = plan(case1_map, {**FAST, "nodes": 3, "stall_iterations": 0})
    for key in ("feasible", "path", "headings", "waypoints", "length", "fitness", "metrics",
                "convergence", "timing", "algorithm", "search", "seed", "evaluations",
                "optimality"):
        assert key in r.to_dict()
    assert len(r.convergence) == FAST["iterations"]
    assert r.evaluations == FAST["population"] * (FAST["iterations"] + 1)
    assert len(r.waypoints) == 5 and len(r.headings) == len(r.path)
    assert r.fitness == pytest.approx(r.convergence[-1])


def test_same_seed_same_path_and_unseeded_reports_its_seed(case1_map):
    a, b = plan(case1_map, FAST), plan(case1_map, FAST)
    assert np.array_equal(a.path, b.path) and np.array_equal(a.convergence, b.convergence)
    c = plan(case1_map, {**FAST, "seed": None})
    assert isinstance(c.seed, int)
    assert np.array_equal(plan(case1_map, {**FAST, "seed": c.seed}).path, c.path)


def test_scale_and_offset_do_not_change_the_plan():
    base = plan(field_map([(50, 50, 10)]), FAST)
    k, off = 100.0, np.array([-7000.0, 3000.0])
    big = field_map([(50 * k + off[0], 50 * k + off[1], 10 * k)],
                    start=np.array([20, 80]) * k + off, goal=np.array([80, 20]) * k + off,
                    robot_radius=0.5 * k,
                    bounds=(off[0], 100 * k + off[0], off[1], 100 * k + off[1]))
    scaled = plan(big, FAST)
    assert scaled.feasible == base.feasible
    assert scaled.length == pytest.approx(base.length * k, rel=1e-6)
    assert np.array(scaled.path) == pytest.approx(np.array(base.path) * k + off, rel=1e-6)


def test_map_errors_name_the_problem():
    with pytest.raises(MapError) as err:
        plan(field_map([(20, 80, 2)]), FAST)
    assert err.value.code == "START_OCCUPIED"
    with pytest.raises(ValueError, match="unknown settings"):
        plan(field_map(), {"populaton": 3})
    with pytest.raises(ValueError, match="unknown algorithm"):
        plan(field_map(), {"algorithm": "aco"})
    for bad in ({"penalty": "flatt"}, {"search": "3d"}, {"nodes": 0}, {"population": 1}):
        with pytest.raises(ValueError):
            plan(field_map(), bad)


def test_a_time_limit_also_bounds_the_route_search():
    """A yardstick that needs 1-2 s (400 discs of dead-end racks) stops at a 0.05 s limit:
    the plan says why and that it was cut short, instead of overrunning the limit."""
    from tests.generated_maps import generate

    r = plan(generate("dead-end", 2), {"seed": 0, "time_limit_s": 0.05})
    assert r.optimality.status == "skipped"
    assert "time limit" in r.optimality.detail
    assert r.cut_short == "time_limit" and r.iterations == 1


def test_callback_stops_and_time_limit_cuts_short(case1_map):
    seen = []
    r = plan(case1_map, {**FAST, "iterations": 500},
             on_progress=lambda p: seen.append((p.iteration, p.best_length)) or p.iteration == 5)
    assert r.cut_short == "stopped" and r.iterations == 5
    assert [i for i, _ in seen] == [1, 2, 3, 4, 5]
    assert all(length > 84 for _, length in seen)
    r = plan(case1_map, {**FAST, "iterations": 100000, "time_limit_s": 0.3,
                         "stall_iterations": 0})
    assert r.cut_short == "time_limit" and r.iterations < 100000
    assert r.timing.total_s < 5


def test_flat_penalty_still_finds_a_path(case1_map):
    r = plan(case1_map, {**FAST, "penalty": "flat", "population": 80, "iterations": 150})
    assert r.feasible


def test_safety_and_smoothness_weights_trade_length_for_what_they_ask():
    m = field_map([(50, 50, 10), (35, 62, 6), (66, 37, 7)])
    base = {"population": 60, "iterations": 150, "seed": 2}
    plain = plan(m, base)
    safe = plan(m, {**base, "safety_weight": 1.0, "safety_margin": 4.0})
    smooth = plan(m, {**base, "smoothness_weight": 50.0})
    assert plain.feasible and safe.feasible and smooth.feasible
    assert safe.metrics.min_clearance > plain.metrics.min_clearance + 1.0
    assert smooth.metrics.bending_energy < plain.metrics.bending_energy
    for r in (plain, safe, smooth):  # every result carries all three objectives' metrics
        assert {"min_clearance", "max_curvature", "bending_energy"} <= set(r.to_dict()["metrics"])
        assert r.length >= r.optimality.shortest_length


def route_problem(m_dict, settings=None):
    from planner.maps import Map
    from planner.problem import build_problem
    from planner.search import resolve
    from planner.settings import PlanSettings

    m = Map.from_dict(m_dict)
    s = PlanSettings(**(settings or {}))
    choice = resolve(m, m.normalized(), s)
    return m, choice.search, build_problem(m, s, choice.search, choice.nodes, choice.encoding)


def test_route_search_seed_is_clear_and_the_answer_never_longer():
    from planner.objectives import path_metrics
    from tests.generated_maps import generate

    for name, index in (("touching", 1), ("corners", 1), ("slalom", 1), ("spiral", 0)):
        m_dict = generate(name, index)
        m, search, problem = route_problem(m_dict)
        assert search == "route"
        enc = problem.encoding
        seed = problem.to_world(enc.decode(np.zeros((1, len(enc.lower))))[0])
        seed[0], seed[-1] = m.start, m.goal
        verdict = path_metrics(seed, m.inflated, m.bounds)
        assert verdict["feasible"], name
        assert np.all(enc.lower <= 0) and np.all(enc.upper >= 0)
        for s in (0, 1):
            r = plan(m_dict, {**FAST, "seed": s})
            assert r.feasible and r.search == "route"
            assert r.length <= verdict["length"] * (1 + 1e-9)


def test_optimality_path_is_the_exact_route(case1_map):
    r = plan(case1_map, FAST)
    route = np.array(r.optimality.path)
    assert route[0].tolist() == case1_map["start"] and route[-1].tolist() == case1_map["goal"]
    chords = np.linalg.norm(np.diff(route, axis=0), axis=1).sum()
    assert chords == pytest.approx(r.optimality.shortest_length, rel=2e-3)
    assert chords <= r.optimality.shortest_length + 1e-9


def test_route_search_without_a_route_falls_back_honestly():
    from tests.hard_maps import sealed

    r = plan(sealed(), {**FAST, "search": "route"})
    assert r.search in ("1d", "2d") and not r.feasible
    assert r.optimality.status == "no_path" and r.optimality.path is None


def test_paper_searches_and_unseeded_auto_keep_the_paper_method(case1_map):
    for paper in ({"search": "1d"}, {"search": "2d"}, {"seeding": "none"}):
        r = plan(case1_map, {**FAST, **paper})
        assert r.search in ("1d", "2d")
    r = plan(case1_map, {**FAST, "search": "route", "nodes": 6})
    assert r.search == "route" and r.nodes == 6 and r.feasible


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(m=random_maps(), seed=st.integers(0, 2**32))
def test_default_plan_is_feasible_whenever_the_exact_route_exists(m, seed):
    try:
        Map.from_dict(m).validate()
    except MapError:
        assume(False)
    s = {"population": 20, "iterations": 25, "seed": seed}
    r = plan(m, s)
    world = Map.from_dict(m)
    if r.optimality.status == "no_path":
        assert not r.feasible
        return
    # At most 12 discs: the yardstick is never skipped on these maps.
    assert r.optimality.status == "exact"
    # The route search's verified seed makes this hold for every map and seed, not by luck.
    assert r.feasible and r.search == "route"
    path = np.array(r.path)
    if len(world.obstacles):
        assert dense_clearance(path, world.inflated) >= -rounding(path, world.scale)
    assert r.length >= r.optimality.shortest_length * (1 - 1e-9)
    assert np.array_equal(plan(m, s).path, r.path)


@pytest.mark.parametrize("offset", [0.0, 1e-12, 1e-9, 1e-7, 1e-5])
def test_a_start_on_or_a_hair_off_a_rim_still_plans_clear(offset):
    # The optimiser's discs are grown by a guard (1e-7 of the map); an end point closer to
    # a rim than that must not find itself inside, or no candidate ever counts as clear.
    # On the rim itself (offset 0) rounding must not put it inside either.
    rim = 10.0 + 0.5
    m = {"bounds": {"x_min": 0, "x_max": 100, "y_min": 0, "y_max": 100},
         "start": [50.0 - rim - offset, 50.0], "goal": [90.0, 62.0],
         "obstacles": [{"x": 50.0, "y": 50.0, "r": 10.0}, {"x": 70.0, "y": 30.0, "r": 5.0}],
         "robot_radius": 0.5}
    for seed in (0, 1):
        r = plan(m, {"seed": seed})
        assert r.feasible and r.optimality.status == "exact"
        assert r.optimality.length_ratio < 1.01


@pytest.mark.parametrize("gap", [1.0, 0.01, 0.001])
def test_start_and_goal_close_together_get_a_short_path(gap):
    # Route margins are fractions of the map; around a disc far smaller than that they
    # once sent the path the long way round (74 times the shortest at gap 0.001).
    m = {"bounds": {"x_min": 0, "x_max": 100, "y_min": 0, "y_max": 100},
         "start": [50 - gap / 2, 50.0], "goal": [50 + gap / 2, 50.0],
         "obstacles": [{"x": 50.0, "y": 50.0, "r": 0.3 * gap}], "robot_radius": 0.0}
    r = plan(m, {"seed": 0})
    assert r.feasible and r.optimality.status == "exact"
    assert r.optimality.length_ratio < 1.02


def test_a_stalled_feasible_best_ends_the_run_as_a_normal_finish(case1_map):
    """Defaults end once the best has stalled; the path is within the stall's tolerance of
    the full budget's, and nothing says the run was cut short."""
    full = plan(case1_map, {"seed": 4, "stall_iterations": 0})
    early = plan(case1_map, {"seed": 4})
    assert full.iterations == 200 and early.iterations < 200
    assert early.cut_short is None and early.feasible
    assert len(early.convergence) == early.iterations
    assert early.evaluations == 50 * (early.iterations + 1)
    # Same seed, same stream: the early run is the full run's first iterations.
    assert np.array_equal(early.convergence, full.convergence[:early.iterations])
    window = early.convergence[-31] - early.convergence[-1]
    assert window <= 1e-5 * early.convergence[-1]
    assert early.length <= full.length * (1 + 1e-3)


def test_stalled_needs_a_feasible_best_and_a_whole_window():
    from planner.objectives import INFEASIBLE_OFFSET
    from planner.plan import stalled

    flat = [2.0] * 31
    assert stalled(flat, 30, 1e-5)
    assert not stalled(flat[:30], 30, 1e-5)  # not yet a whole window behind the best
    assert not stalled(flat, 0, 1e-5)  # 0: never
    assert not stalled([2.1] + [2.0] * 30, 30, 1e-5)  # improved by 5 % over the window
    assert stalled([2.00001] + [2.0] * 30, 30, 1e-5)
    infeasible = [INFEASIBLE_OFFSET + 1.0] * 31
    assert not stalled(infeasible, 30, 1e-5)


def tiny_trip(gap: float) -> dict:
    """Start and goal ``gap`` of a 100 m map apart, round a disc a fifth of that in radius."""
    return field_map([(50 + gap * 50, 40, gap * 20)], start=(50, 40), goal=(50 + gap * 100, 40),
                     robot_radius=0.0)


def test_a_route_plan_far_over_the_shortest_is_planned_again_by_the_1d_search():
    """The corridor's margins stop at 4e-7 of the map: on a trip of 1e-6 of it the route
    plan was 4.0 times the exact shortest. The 1-D search's answer is kept, with the
    evaluations of both, and the same seed gives the same path."""
    alone = plan(tiny_trip(1e-6), {"seed": 0, "search": "route"})
    assert alone.optimality.length_ratio > 3.0  # what the route search gives by itself
    chosen = plan(tiny_trip(1e-6), {"seed": 0})
    assert chosen.feasible and chosen.search == "1d"
    assert chosen.optimality.length_ratio < 1.2
    again = plan(tiny_trip(1e-6), {"seed": 0, "search": "1d"})
    assert chosen.evaluations == alone.evaluations + again.evaluations
    assert np.array_equal(chosen.path, again.path)
    assert np.array_equal(plan(tiny_trip(1e-6), {"seed": 0}).path, chosen.path)


@pytest.mark.parametrize("search", ["1d", "2d"])
@pytest.mark.parametrize("gap", [1e-2, 1e-3, 1e-5])
def test_the_warm_start_scales_with_a_trip_much_shorter_than_the_map(search, gap):
    """The warm route's margins and the jitter round it were fractions of the map, the
    whole trip or more: the 2-D search came back 1.10 times the shortest with start and goal
    1e-2 of the map apart, 24 times at 1e-3 and 1,100 times at 1e-5."""
    r = plan(tiny_trip(gap), {"seed": 0, "search": search})
    assert r.feasible and r.optimality.status == "exact"
    assert r.optimality.length_ratio < 1.05


def test_a_route_plan_near_the_shortest_is_not_planned_again():
    first = plan(tiny_trip(1e-3), {"seed": 0})
    assert first.search == "route" and first.optimality.length_ratio < 1.05
    assert first.evaluations == plan(tiny_trip(1e-3), {"seed": 0, "search": "route"}).evaluations
