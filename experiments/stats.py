"""Interval estimates for few-seed results, as rliable (Agarwal et al. 2021, "Deep RL at the
Edge of the Statistical Precipice") computes them: the interquartile mean (IQM: the mean of
the middle 50 % of all seed × task scores) with a stratified-bootstrap 95 % confidence
interval (seeds resampled with replacement within each task). Our own numpy version: rliable
pins old numpy/scipy and arch; this one vectorises the resampling, tested against scipy.
"""

from __future__ import annotations

import numpy as np

REPS = 2000  # bootstrap replicates (rliable's default is 2000 for aggregate metrics)


def sample_std(x) -> float:
    """The std over seeds that the reports quote: ddof 1 (0.0 for a single seed)."""
    x = np.asarray(x, np.float64).reshape(-1)
    return float(x.std(ddof=1)) if x.size > 1 else 0.0


def iqm(x: np.ndarray, axis=None) -> np.ndarray:
    """25 %-trimmed mean (``scipy.stats.trim_mean(x, 0.25)``) over ``axis`` (all when None)."""
    x = np.asarray(x, np.float64)
    if axis is None:
        x, axis = x.reshape(-1), 0
    x = np.sort(np.moveaxis(x, axis, -1), axis=-1)
    n = x.shape[-1]
    cut = int(0.25 * n)
    return x[..., cut : n - cut].mean(axis=-1)


def stratified_bootstrap_ci(
    scores: np.ndarray, reps: int = REPS, conf: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """``(IQM, low, high)`` of a ``[n_seeds, n_tasks]`` score matrix: the percentile interval
    of the IQM over ``reps`` resamplings of the seeds, independently per task."""
    scores = np.asarray(scores, np.float64)
    if scores.ndim != 2 or scores.size == 0:
        raise ValueError(f"expected a [seeds, tasks] matrix, got shape {scores.shape}")
    n, t = scores.shape
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(reps, n, t))
    samples = scores[idx, np.arange(t)]  # [reps, n, t]: seeds resampled within each task
    boot = iqm(samples.reshape(reps, -1), axis=-1)
    lo, hi = np.quantile(boot, [(1 - conf) / 2, (1 + conf) / 2])
    return float(iqm(scores)), float(lo), float(hi)


def seed_task_matrix(rows: list[dict], field: str) -> np.ndarray | None:
    """``[seeds, tasks]`` of ``field`` from results rows of one algorithm and k (None when a
    row lacks it or the grid is not complete)."""
    seeds = sorted({r["seed"] for r in rows})
    tasks = sorted({r["test_task"] for r in rows})
    cell = {(r["seed"], r["test_task"]): r.get(field) for r in rows}
    if len(cell) != len(seeds) * len(tasks) or any(v is None for v in cell.values()):
        return None
    return np.array([[cell[(s, p)] for p in tasks] for s in seeds], np.float64)
