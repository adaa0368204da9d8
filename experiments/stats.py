"""Interval estimates for few-seed results, as rliable (Agarwal et al. 2021, "Deep RL at the
Edge of the Statistical Precipice") computes them: the interquartile mean (IQM: the mean of
the middle 50 % of all seed × task scores) with a stratified-bootstrap 95 % confidence
interval (seeds resampled with replacement within each task). Our own numpy version: rliable
pins old numpy/scipy and arch; this one vectorises the resampling, tested against scipy.
"""

from __future__ import annotations

from math import comb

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


def expected_best_of(per_seed, n: int = 5, higher: bool = True) -> float:
    """The expected best of ``n`` seeds drawn without replacement from the ``N`` observed
    (the paper's "best of 5" as an estimate rather than one draw): the i-th smallest of N is
    the largest of a random n-subset with probability C(i − 1, n − 1) / C(N, n). With N ≤ n
    it is the observed best."""
    x = np.sort(np.asarray(per_seed, np.float64).reshape(-1))
    if not higher:
        x = -x[::-1]
    big_n = x.size
    if big_n <= n:
        best = x[-1]
    else:
        i = np.arange(1, big_n + 1)
        w = np.array([comb(int(j) - 1, n - 1) for j in i], np.float64) / comb(big_n, n)
        best = float(w @ x)
    return float(best if higher else -best)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's P(X > Y) of two ``[seeds, tasks]`` score matrices: per task, the
    Mann–Whitney U statistic over all seed pairs (ties count ½) over the pair count, averaged
    over tasks."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    gt = (x[:, None, :] > y[None, :, :]).mean(axis=(0, 1))
    eq = (x[:, None, :] == y[None, :, :]).mean(axis=(0, 1))
    return float((gt + 0.5 * eq).mean())


def paired_comparison(
    x: np.ndarray, y: np.ndarray, reps: int = REPS, conf: float = 0.95, seed: int = 0
) -> dict:
    """Algorithm X against Y on ``[seeds, tasks]`` score matrices whose cells are paired (seed
    s of both saw the same demos on task p): the IQM difference IQM(X) − IQM(Y) and the
    probability of improvement, each with a stratified-bootstrap interval: for the difference
    one resample of seeds per task is applied to *both* matrices (the pairing kept); for the
    probability of improvement each is resampled on its own (rliable's). ``decided``:
    the difference's interval excludes 0 (``sign`` +1 when X is higher, −1 lower, 0 neither)."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.shape != y.shape or x.ndim != 2 or x.size == 0:
        raise ValueError(f"expected two [seeds, tasks] matrices of one shape: {x.shape}, {y.shape}")
    n, t = x.shape
    idx = np.random.default_rng(seed).integers(0, n, size=(reps, n, t))
    xs, ys = x[idx, np.arange(t)], y[idx, np.arange(t)]  # [reps, n, t], the same cells
    diff = iqm(xs.reshape(reps, -1), axis=-1) - iqm(ys.reshape(reps, -1), axis=-1)
    # P(X > Y) compares every seed of X with every seed of Y, so, as in rliable, its
    # resampling is independent per algorithm (a shared one weighs the paired cells twice)
    ys_ind = y[np.random.default_rng(seed + 1).integers(0, n, size=(reps, n, t)), np.arange(t)]
    gt = (xs[:, :, None, :] > ys_ind[:, None, :, :]).mean(axis=(1, 2))
    eq = (xs[:, :, None, :] == ys_ind[:, None, :, :]).mean(axis=(1, 2))
    poi = (gt + 0.5 * eq).mean(axis=-1)
    q = [(1 - conf) / 2, (1 + conf) / 2]
    d_lo, d_hi = (float(v) for v in np.quantile(diff, q))
    p_lo, p_hi = (float(v) for v in np.quantile(poi, q))
    sign = 1 if d_lo > 0 else -1 if d_hi < 0 else 0
    return {
        "iqm_diff": float(iqm(x) - iqm(y)),
        "diff_low": d_lo,
        "diff_high": d_hi,
        "poi": probability_of_improvement(x, y),
        "poi_low": p_lo,
        "poi_high": p_hi,
        "decided": sign != 0,
        "sign": sign,
        "runs": int(x.size),
    }
