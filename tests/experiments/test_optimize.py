"""experiments.optimize: GA (thesis 8.1) and differential evolution on analytic functions."""

from __future__ import annotations

import functools
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from experiments.optimize import (
    DEConfig,
    Evaluator,
    GAConfig,
    differential_evolution,
    genetic_algorithm,
    uniform_population,
)

CENTRE_4D = np.array([0.2, -0.5, 0.7, 0.1])
WEIGHTS_4D = np.array([1.0, 2.0, 4.0, 8.0])


def bowl_4d(x: np.ndarray) -> float:
    """Ill-scaled, non-separable bowl; minimum 0 at CENTRE_4D (positive definite)."""
    d = x - CENTRE_4D
    return float(np.sum(WEIGHTS_4D * d**2) + d[0] * d[1])


def parabola_1d(x: np.ndarray, centre: float = 63.0) -> float:
    return float((x[0] - centre) ** 2)


def staircase_1d(x: np.ndarray) -> float:
    """Piecewise constant like eq. 8.1: zero derivative almost everywhere, minimum 0 on (33.6, 35.6)."""
    return float(np.floor(abs(x[0] - 34.6)))


def linear_4d(x: np.ndarray) -> float:
    """Minimum at the lower corner of the box: drives designs onto the bounds."""
    return float(np.sum(x))


BUDGET = GAConfig().max_evaluations


@pytest.mark.parametrize("seed", range(5))
def test_ga_finds_1d_minimum(seed):
    res = genetic_algorithm(parabola_1d, [(0.0, 90.0)], seed=seed)
    assert abs(res.x[0] - 63.0) < 0.01
    assert res.n_evaluations <= BUDGET


@pytest.mark.parametrize("seed", range(5))
def test_ga_and_de_find_4d_minimum_on_same_budget(seed):
    bounds = [(-1.0, 1.0)] * 4
    ga = genetic_algorithm(bowl_4d, bounds, seed=seed)
    de = differential_evolution(bowl_4d, bounds, DEConfig.for_budget(ga.n_evaluations), seed=seed)
    for res in (ga, de):
        assert np.max(np.abs(res.x - CENTRE_4D)) < 0.06, res.method
        assert res.fun < 0.01, res.method
    assert de.n_evaluations <= ga.n_evaluations <= BUDGET


@pytest.mark.parametrize("seed", range(3))
def test_plateau_fitness_like_eq_8_1(seed):
    for res in (
        genetic_algorithm(staircase_1d, [(0.0, 90.0)], seed=seed),
        differential_evolution(staircase_1d, [(0.0, 90.0)], seed=seed),
    ):
        assert res.fun == 0.0
        assert 33.6 < res.x[0] < 35.6


def test_de_reaches_1d_minimum():
    res = differential_evolution(parabola_1d, [(0.0, 90.0)], DEConfig.for_budget(BUDGET), seed=3)
    assert abs(res.x[0] - 63.0) < 0.01


@pytest.mark.parametrize("method", ["ga", "de"])
def test_bounds_never_violated(method):
    lower = np.array([0.0, -2.0, 5.0, -1.0])
    upper = np.array([1.0, 3.0, 6.0, 0.0])
    seen: list[np.ndarray] = []

    def recording(x):
        seen.append(np.array(x))
        return linear_4d(x)

    bounds = list(zip(lower, upper))
    if method == "ga":
        res = genetic_algorithm(recording, bounds, seed=11)
    else:
        res = differential_evolution(recording, bounds, seed=11)
    X = np.array(seen)
    assert len(X) == res.n_evaluations > 100
    assert np.all(X >= lower) and np.all(X <= upper)
    assert np.all(res.final_population >= lower) and np.all(res.final_population <= upper)
    # the minimum is the lower corner: both get close to it
    assert np.max(res.x - lower) < 0.05 * np.max(upper - lower)


@pytest.mark.parametrize("method", ["ga", "de"])
def test_same_seed_same_history_bit_for_bit(method):
    run = genetic_algorithm if method == "ga" else differential_evolution
    a = run(bowl_4d, [(-1.0, 1.0)] * 4, seed=7)
    b = run(bowl_4d, [(-1.0, 1.0)] * 4, seed=7)
    c = run(bowl_4d, [(-1.0, 1.0)] * 4, seed=8)
    assert a.as_dict() == b.as_dict()
    assert np.array_equal(a.final_population, b.final_population)
    assert a.as_dict()["history"] != c.as_dict()["history"]


def test_history_shape_and_monotone_best():
    cfg = GAConfig(population_size=30, generations=20)
    ga = genetic_algorithm(bowl_4d, [(-1.0, 1.0)] * 4, cfg, seed=2)
    assert [g.index for g in ga.history] == list(range(21))
    best = [g.best_fitness for g in ga.history]
    assert all(b1 <= b0 for b0, b1 in zip(best, best[1:]))
    assert all(g.mean_fitness >= g.best_fitness for g in ga.history)
    assert ga.history[-1].best_fitness == ga.fun
    de = differential_evolution(bowl_4d, [(-1.0, 1.0)] * 4, DEConfig(generations=5), seed=2)
    assert [g.index for g in de.history] == list(range(6))
    assert de.history[-1].best_fitness == de.fun
    assert de.history[-1].mean_fitness == pytest.approx(float(np.mean(de.final_fitness)))


def test_evaluation_cache_counts():
    calls = []

    def counted(x):
        calls.append(1)
        return bowl_4d(x)

    ev = Evaluator(counted)
    X = np.array([[0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
    f = ev.evaluate(X)
    assert f[0] == f[2] and len(calls) == 2 and ev.n_evaluations == 2 and ev.n_requests == 3
    first = genetic_algorithm(ev, [(-1.0, 1.0)] * 4, seed=4)
    n_after_first = ev.n_evaluations
    assert n_after_first == len(calls)
    # elites are carried over, never re-evaluated: fewer calls than designs requested
    assert first.n_requests - 3 == 30 * 21
    assert n_after_first - 2 <= GAConfig().max_evaluations < first.n_requests - 3
    # the same run again through the same evaluator costs nothing and gives the same answer
    again = genetic_algorithm(ev, [(-1.0, 1.0)] * 4, seed=4)
    assert ev.n_evaluations == n_after_first
    assert again.fun == first.fun and np.array_equal(again.x, first.x)


def test_adaptive_step_shrinks_without_progress_and_grows_with_it():
    flat = genetic_algorithm(lambda x: 1.0, [(0.0, 1.0)], GAConfig(generations=6), seed=0)
    steps = [g.step for g in flat.history]
    assert steps == [1.0, 1.0, 0.25, 0.0625, 0.015625, 0.00390625, 0.0009765625]
    improving = genetic_algorithm(parabola_1d, [(0.0, 90.0)], GAConfig(generations=20), seed=0)
    s = [g.step for g in improving.history]
    b = [g.best_fitness for g in improving.history]
    for g in range(2, len(s)):
        expected = min(1.0, s[g - 1] * 4.0) if b[g - 1] < b[g - 2] else max(1e-6, s[g - 1] / 4.0)
        assert s[g] == expected


def test_parallel_evaluation_bit_identical_to_serial():
    fit = functools.partial(parabola_1d, centre=20.0)
    cfg = GAConfig(population_size=10, generations=4)
    serial = genetic_algorithm(fit, [(0.0, 90.0)], cfg, seed=5)
    with ProcessPoolExecutor(max_workers=2) as pool:
        parallel = genetic_algorithm(Evaluator(fit, pool.map), [(0.0, 90.0)], cfg, seed=5)
        de_par = differential_evolution(Evaluator(fit, pool.map), [(0.0, 90.0)], DEConfig(10, 3), seed=5)
    de_ser = differential_evolution(fit, [(0.0, 90.0)], DEConfig(10, 3), seed=5)
    assert parallel.as_dict() == serial.as_dict()
    assert de_par.as_dict() == de_ser.as_dict()


def test_de_starts_from_the_ga_initial_population():
    pop = uniform_population([(-1.0, 1.0)] * 4, 30, seed=9)
    ga = genetic_algorithm(bowl_4d, [(-1.0, 1.0)] * 4, GAConfig(generations=1), seed=9)
    de = differential_evolution(bowl_4d, [(-1.0, 1.0)] * 4, DEConfig(generations=1), seed=9)
    f0 = np.array([bowl_4d(x) for x in pop])
    assert ga.history[0].best_fitness == de.history[0].best_fitness == f0.min()
    assert ga.history[0].mean_fitness == de.history[0].mean_fitness == pytest.approx(f0.mean())


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"population_size": 2}, "GAConfig.population_size"),
        ({"generations": 0}, "GAConfig.generations"),
        ({"crossover_fraction": 1.5}, "GAConfig.crossover_fraction"),
        ({"elite_count": 30}, "GAConfig.elite_count"),
        ({"step_factor": 1.0}, "GAConfig.step_factor"),
        ({"initial_step": 0.0}, "GAConfig.initial_step"),
    ],
)
def test_bad_ga_config_is_refused(kwargs, field):
    with pytest.raises(ValueError, match=field):
        GAConfig(**kwargs)


def test_bad_bounds_and_de_config_are_refused():
    with pytest.raises(ValueError, match="bounds"):
        genetic_algorithm(parabola_1d, [(1.0, 0.0)])
    with pytest.raises(ValueError, match="bounds"):
        genetic_algorithm(parabola_1d, [(0.0, float("inf"))])
    with pytest.raises(ValueError, match="DEConfig.population_size"):
        DEConfig(population_size=3)
    with pytest.raises(ValueError, match="DEConfig.for_budget"):
        DEConfig.for_budget(40)
    with pytest.raises(ValueError, match="Evaluator.fitness"):
        Evaluator(lambda x: float("nan")).evaluate(np.zeros((1, 1)))


def test_crossover_and_mutation_counts_match_thesis():
    cfg = GAConfig()
    assert (cfg.population_size, cfg.generations) == (30, 20)
    assert cfg.n_crossover == 22 and cfg.n_mutation == 6  # 80 % of the 28 non-elite children
    assert cfg.max_evaluations == 30 + 20 * 28


def test_batch_evaluator_sees_each_uncached_design_once():
    batches: list[int] = []

    def batch(designs):
        batches.append(len(designs))
        return [bowl_4d(x) for x in designs]

    ev = Evaluator(batch_fn=batch)
    res = genetic_algorithm(ev, [(-1.0, 1.0)] * 4, GAConfig(generations=3), seed=1)
    ref = genetic_algorithm(bowl_4d, [(-1.0, 1.0)] * 4, GAConfig(generations=3), seed=1)
    assert res.as_dict() == ref.as_dict()
    assert len(batches) == 4 and batches[0] == 30 and all(b <= 28 for b in batches[1:])
    assert sum(batches) == ev.n_evaluations
    with pytest.raises(ValueError, match="exactly one"):
        Evaluator()
    with pytest.raises(ValueError, match="exactly one"):
        Evaluator(bowl_4d, batch_fn=batch)
