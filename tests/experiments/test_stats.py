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
