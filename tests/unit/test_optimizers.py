import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planner.experiments.ablation import READINGS
from planner.functions import BENCHMARKS
from planner.optimizers import ALGORITHMS, GWOWOA, make_algorithm, minimize
from planner.optimizers.base import StepContext, Swarm
from planner.optimizers.init import initial_population, tent_population, tent_sequence

# Mean F1 (30-D, 30 agents, 500 iterations) in the GWO and WOA papers: GWO 6.6e-28,
# WOA 1.4e-30, PSO 1.4e-4. The bounds leave an order of magnitude or more of slack.
F1_BOUND = {"gwo-woa": 1e-25, "gwo": 1e-25, "woa": 1e-25, "pso": 1e-2}


@pytest.mark.parametrize("name", sorted(ALGORITHMS))
def test_f1_reaches_literature_values(name):
    bm = BENCHMARKS["F1"]
    lo, hi = bm.bounds()
    results = [minimize(bm.f, lo, hi, make_algorithm(name), 30, 500,
                        np.random.default_rng(seed)).fun for seed in range(3)]
    assert np.median(results) < F1_BOUND[name]


def test_shekel_known_minimum():
    bm = BENCHMARKS["F4"]
    assert bm.f(np.array([[4.0, 4.0, 4.0, 4.0]]))[0] == pytest.approx(-10.5364, abs=1e-3)
    lo, hi = bm.bounds()
    r = minimize(bm.f, lo, hi, make_algorithm("gwo-woa"), 30, 500, np.random.default_rng(0))
    assert r.fun < -10.4  # the deepest of the ten foxholes, not a local one (-5.1 and above)
    assert r.x == pytest.approx([4.0, 4.0, 4.0, 4.0], abs=0.1)


def test_tent_population_stays_spread_over_the_box():
    lo, hi = np.full(30, -100.0), np.full(30, 100.0)
    X = tent_population(300, lo, hi, np.random.default_rng(0))
    assert len(np.unique(X.round(9), axis=0)) == 300
    for j in range(30):
        counts, _ = np.histogram(X[:, j], bins=10, range=(-100, 100))
        assert counts.min() >= 5  # no decile of any axis left empty or near-empty


def test_tent_map_with_q_one_half_does_not_collapse():
    # Reading R1: the naive map with q = 0.5 reaches exactly 0 after ~50 steps.
    r = tent_sequence(400, 8, 0.5, np.random.default_rng(0))
    assert r[-100:].std(axis=0).min() > 0.1
    assert np.all((r > 0) & (r < 1))


def test_same_seed_same_run_and_shared_initial_population():
    bm = BENCHMARKS["F5"]
    lo, hi = bm.bounds()
    runs = [minimize(bm.f, lo, hi, make_algorithm("gwo-woa"), 20, 50,
                     np.random.default_rng(42)) for _ in range(2)]
    assert runs[0].convergence == runs[1].convergence
    X0 = np.random.default_rng(3).uniform(lo, hi, (20, 30))
    for name in ALGORITHMS:
        seen = []

        def recording(X, seen=seen):
            seen.append(X.copy())
            return bm.f(X)

        minimize(recording, lo, hi, make_algorithm(name), 20, 1, np.random.default_rng(0),
                 initial=X0)
        assert np.array_equal(seen[0], X0), name  # every algorithm starts from these wolves
        assert not np.array_equal(seen[1], X0), name  # and then moves them


def test_progress_callback_sees_every_iteration_and_can_stop():
    bm = BENCHMARKS["F1"]
    lo, hi = bm.bounds()
    seen = []

    def stop_at_ten(p):
        seen.append(p.iteration)
        return p.iteration == 10

    r = minimize(bm.f, lo, hi, make_algorithm("gwo"), 10, 100, np.random.default_rng(0),
                 on_progress=stop_at_ten)
    assert seen == list(range(1, 11))
    assert r.stopped and r.iterations == 10 and len(r.convergence) == 10
    assert r.evaluations == 10 * 11
    assert np.all(np.diff(r.convergence) <= 0)


def test_gwo_woa_rejects_unknown_readings():
    for bad in ({"exploration": "sideways"}, {"draws": "per-wolf"}, {"update": "async"},
                {"member": "half"}, {"P": 1.5}, {"l_min": 1.0}):
        with pytest.raises(ValueError):
            GWOWOA(**bad)


@pytest.mark.parametrize("reading", READINGS, ids=lambda r: r.label)
def test_every_reading_of_gwo_woa_converges_on_the_sphere(reading):
    # A broken branch (a sign, a wrong target) leaves F1 in the hundreds after 200 steps;
    # every reading reaches 1e-5 or far below (Algorithm 1's branches are the slowest).
    bm = BENCHMARKS["F1"]
    lo, hi = bm.bounds()
    results = [minimize(bm.f, lo, hi, reading.algorithm, 30, 200, np.random.default_rng(seed),
                        tent_q=reading.tent_q).fun for seed in range(2)]
    assert np.median(results) < 1e-3


def _swarm(n=40, d=6, seed=0):
    X = np.random.default_rng(seed).uniform(-10, 10, (n, d))
    f = np.sum(X**2, axis=1)
    return Swarm(X, f, X.copy(), f.copy(), np.zeros_like(X))


def _step(algorithm, swarm, t, seed=1):
    """One step at iteration t of 1000 (t = 999: a = 0.002, so |A| < 1 for every draw)."""
    d = swarm.X.shape[1]
    ctx = StepContext(np.random.default_rng(seed), t, 1000, np.full(d, -10.0),
                      np.full(d, 10.0))
    return algorithm.step(swarm, ctx).X


def test_exploration_readings_choose_opposite_targets():
    # With |A| < 1 and P = 1, Section 3.4 moves every wolf onto alpha (encircle) or the mean
    # of the three leaders (hunt); Algorithm 1's branches send encircling wolves to random
    # members instead, away from both.
    for exploration, expect_only_leaders in (("section", True), ("algorithm", False)):
        swarm = _swarm()
        new = _step(GWOWOA(P=1.0, exploration=exploration), swarm, 999)
        leaders = swarm.leaders(3)
        near = (np.abs(new - leaders[0]).max(axis=1) < 0.1) | (
            np.abs(new - leaders.mean(axis=0)).max(axis=1) < 0.1)
        assert near.all() == expect_only_leaders, exploration


def test_draws_per_dimension_mix_the_branches_within_a_wolf():
    # Late, with P = 1, each coordinate lands on alpha's or on the leaders' mean; drawn per
    # agent a wolf takes one branch whole, drawn per dimension it mixes them.
    for draws, mixed_rows_expected in (("mixed", False), ("dimension", True)):
        swarm = _swarm()
        new = _step(GWOWOA(P=1.0, draws=draws), swarm, 999)
        leaders = swarm.leaders(3)
        on_alpha = np.abs(new - leaders[0]) < 0.1
        on_mean = np.abs(new - leaders.mean(axis=0)) < 0.1
        assert (on_alpha | on_mean).all()
        mixed_rows = ~on_alpha.all(axis=1) & ~on_mean.all(axis=1)
        assert mixed_rows.any() == mixed_rows_expected, draws


def test_in_place_updates_differ_only_through_already_moved_members():
    swarm = _swarm()
    sync, in_place = GWOWOA(), GWOWOA(update="in-place")
    early_sync, early_in_place = _step(sync, swarm, 0), _step(in_place, swarm, 0)
    assert np.array_equal(early_sync[0], early_in_place[0])  # nobody moved before wolf 0
    assert not np.array_equal(early_sync, early_in_place)  # later wolves see moved ones
    # Late in the run |A| < 1: no wolf looks at a random member, so the two agree exactly.
    assert np.array_equal(_step(sync, swarm, 999), _step(in_place, swarm, 999))


def test_unguarded_tent_map_with_q_one_half_collapses():
    # What the re-seeding guard prevents (reading R1): 300 wolves, most at the bound.
    lo, hi = np.full(30, -100.0), np.full(30, 100.0)
    X = initial_population("tent-unguarded", 300, lo, hi, np.random.default_rng(0), 0.5)
    assert np.all(X[100:] == -100.0)
    guarded = initial_population("tent", 300, lo, hi, np.random.default_rng(0), 0.5)
    assert len(np.unique(guarded.round(9), axis=0)) == 300


def test_whole_member_reading_copies_one_individual():
    # Algorithm 1's branches late in a run send encircling wolves (almost) onto X_rand: one
    # individual of the population when read as a whole, a patchwork of several otherwise.
    swarm = _swarm()
    for member, onto_individuals in (("whole", True), ("coordinate", False)):
        new = _step(GWOWOA(P=1.0, exploration="algorithm", member=member), swarm, 999)
        hunted = np.abs(new - swarm.leaders(3).mean(axis=0)).max(axis=1) < 0.1
        gap = np.abs(new[~hunted, None, :] - swarm.X[None]).max(axis=2).min(axis=1)
        assert hunted.sum() < len(new)
        assert bool(np.all(gap < 0.1)) == onto_individuals, member


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from([0.0, 1.0, 2.0, -1.0, np.inf, np.nan]) | st.floats(-5, 5),
                min_size=1, max_size=40), st.integers(1, 5))
def test_leaders_are_the_first_of_a_stable_sort(values, k):
    """Ties keep the swarm's order and NaN comes last, as np.argsort(kind="stable")."""
    best_f = np.array(values, float)
    best_X = np.arange(len(best_f), dtype=float)[:, None] * np.ones((1, 2))
    swarm = Swarm(best_X.copy(), best_f.copy(), best_X, best_f, np.zeros_like(best_X))
    expected = best_X[np.argsort(best_f, kind="stable")[:k]]
    assert np.array_equal(swarm.leaders(k), expected)


@pytest.mark.parametrize("member", ["whole", "coordinate"])
def test_woa_x_rand_is_a_whole_whale_or_taken_coordinate_by_coordinate(member):
    """The step against Eqs. (8)-(13) replayed from the same draws; "whole" keeps the
    stream the option came to (one member index per whale)."""
    from planner.optimizers import WOA

    n, d, t, iterations = 40, 5, 3, 10
    rng = np.random.default_rng(9)
    X = rng.random((n, d))
    swarm = Swarm(X, rng.random(n), X.copy(), rng.random(n), np.zeros_like(X))
    ctx = StepContext(np.random.default_rng(1), t, iterations, np.zeros(d), np.ones(d))
    got = WOA(member=member).step(swarm, ctx).X

    replay, progress = np.random.default_rng(1), t / iterations
    a = 2.0 * (1 - progress)
    A = (2.0 * a * replay.random(n) - a)[:, None]
    C = (2.0 * replay.random(n))[:, None]
    l = ((-1.0 - progress - 1.0) * replay.random(n) + 1.0)[:, None]
    p = replay.random(n)[:, None]
    if member == "whole":
        picks = np.repeat(replay.integers(n, size=n)[:, None], d, axis=1)
    else:
        picks = replay.integers(n, size=(n, d))
        assert np.mean([len(set(row)) > 1 for row in picks]) > 0.9
    best = swarm.leaders(1)[0]
    target = np.where(np.abs(A) >= 1.0, X[picks, np.arange(d)], best)
    spiral = np.abs(best - X) * np.exp(l) * np.cos(2 * np.pi * l) + best
    assert np.array_equal(got, np.where(p < 0.5, target - A * np.abs(C * target - X), spiral))


def test_woa_refuses_an_unknown_member_reading():
    from planner.optimizers import WOA

    with pytest.raises(ValueError, match="member"):
        WOA(member="row")
