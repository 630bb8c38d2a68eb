import numpy as np
import pytest

from planner.functions import BENCHMARKS
from planner.optimizers import ALGORITHMS, make_algorithm, minimize
from planner.optimizers.init import tent_population, tent_sequence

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
    # NOTES.md item 1: the naive map with q = 0.5 reaches exactly 0 after ~50 steps.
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
