"""The interval estimates (experiments/stats.py) against scipy and basic properties."""

import numpy as np
import pytest
from scipy import stats as sp

from experiments.stats import iqm, seed_task_matrix, stratified_bootstrap_ci


@pytest.mark.parametrize("n", [1, 3, 4, 7, 25, 40])
def test_iqm_is_scipys_25_percent_trimmed_mean(n):
    x = np.random.default_rng(n).normal(size=n)
    np.testing.assert_allclose(iqm(x), sp.trim_mean(x, 0.25), rtol=1e-12)
    m = np.random.default_rng(0).normal(size=(5, n))
    np.testing.assert_allclose(iqm(m, axis=1), sp.trim_mean(m, 0.25, axis=1), rtol=1e-12)


def test_iqm_ignores_outlying_seeds_that_move_the_mean():
    scores = np.array([[0.9, 0.8], [0.85, 0.9], [0.88, 0.86], [-5.0, 0.87]])  # one seed failed
    assert iqm(scores) > 0.85 > scores.mean()


def test_bootstrap_interval_holds_the_estimate_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(1)
    few = rng.normal(0.5, 0.1, size=(5, 5))
    many = rng.normal(0.5, 0.1, size=(80, 5))
    est, lo, hi = stratified_bootstrap_ci(few)
    assert lo <= est <= hi and hi - lo > 0
    _, lo2, hi2 = stratified_bootstrap_ci(many)
    assert hi2 - lo2 < (hi - lo) / 2
    assert stratified_bootstrap_ci(np.full((5, 3), 0.7))[1:] == (0.7, 0.7)
    assert stratified_bootstrap_ci(few) == (est, lo, hi)  # seeded: the report is reproducible
    with pytest.raises(ValueError, match="seeds, tasks"):
        stratified_bootstrap_ci(np.zeros(4))


def test_the_bootstrap_is_stratified_over_tasks():
    """Every replicate keeps one column per task: a task whose seeds all agree contributes
    that value to each replicate, so a matrix of two constant tasks has a degenerate interval
    (an unstratified resample over all cells would mix the tasks' counts and vary)."""
    m = np.array([[0.0, 1.0]] * 6)
    assert stratified_bootstrap_ci(m)[1:] == (0.5, 0.5)


def test_seed_task_matrix_from_rows():
    rows = [{"seed": s, "test_task": p, "score": s + 10 * p} for s in (3, 1) for p in (0, 1)]
    np.testing.assert_array_equal(seed_task_matrix(rows, "score"), [[1, 11], [3, 13]])
    assert seed_task_matrix(rows[:3], "score") is None
    assert seed_task_matrix([{**rows[0], "score": None}], "score") is None


def test_expected_best_of_5_is_the_mean_over_every_5_subset():
    from itertools import combinations

    from experiments.stats import expected_best_of

    x = np.random.default_rng(3).normal(size=9)
    brute = np.mean([max(c) for c in combinations(x, 5)])
    np.testing.assert_allclose(expected_best_of(x, 5), brute, rtol=1e-12)
    brute_low = np.mean([min(c) for c in combinations(x, 5)])
    np.testing.assert_allclose(expected_best_of(x, 5, higher=False), brute_low, rtol=1e-12)
    assert expected_best_of(x[:5], 5) == x[:5].max()  # 5 seeds: the observed best
    assert expected_best_of(x[:3], 5) == x[:3].max()


def test_probability_of_improvement_counts_pairs_and_ties():
    from experiments.stats import probability_of_improvement

    x = np.array([[1.0, 0.0], [2.0, 0.0]])
    y = np.array([[1.0, 1.0], [0.0, 1.0]])
    # task 0: pairs (1,1) tie, (1,0) win, (2,1) win, (2,0) win → 3.5 / 4; task 1: all lose
    assert probability_of_improvement(x, y) == pytest.approx((3.5 / 4 + 0.0) / 2)
    assert probability_of_improvement(x, x) == pytest.approx(0.5)
    assert probability_of_improvement(y, x) == pytest.approx(1 - (3.5 / 4) / 2)


def test_paired_comparison_decides_a_consistent_gap_and_not_noise():
    """A gap of 0.1 on every paired cell, over noise shared by the pair (the same demos), is
    decided with 20 seeds though each algorithm's own spread (0.5) dwarfs it; two draws of
    one distribution are not."""
    from experiments.stats import paired_comparison

    rng = np.random.default_rng(4)
    shared = rng.normal(0.5, 0.5, size=(20, 5))
    a = paired_comparison(shared + 0.1 + rng.normal(0, 0.02, size=(20, 5)), shared)
    assert a["decided"] and a["sign"] == 1 and a["diff_low"] > 0
    assert a["poi"] > 0.5 and a["poi_low"] <= a["poi"] <= a["poi_high"]
    # no gap: at the 95 % level about 1 in 20 comparisons is decided by chance, not 1 in 4
    null = [
        paired_comparison(
            rng.normal(0.5, 0.5, size=(20, 5)), rng.normal(0.5, 0.5, size=(20, 5)), reps=500
        )
        for _ in range(40)
    ]
    assert sum(c["decided"] for c in null) <= 6
    assert all((c["sign"] != 0) == c["decided"] for c in null)
    assert all(c["diff_low"] <= c["diff_high"] for c in null)
    low = paired_comparison(shared, shared + 0.1)
    assert low["sign"] == -1
    with pytest.raises(ValueError, match="one shape"):
        paired_comparison(np.zeros((3, 2)), np.zeros((4, 2)))
