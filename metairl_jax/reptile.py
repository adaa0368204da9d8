"""Reptile (Nichol et al. 2018) on pytrees: θ_G ← θ_G + ε·(mean_b θ_b − θ_G).

Observation normalisers (``RunningStats``) travel with the parameters they feed. Their mean
and variance are interpolated like weights; their *count* is not a parameter: it says how much
evidence the statistics hold. Interpolated, it grows with every meta-iteration, until the
transferred normaliser carries the weight of the whole meta-training and the test task can
hardly move it. ``transfer_stats`` caps it instead: a transferred normaliser is the
meta-learned mean/var as a prior worth ``count`` samples, which the task's own data then
outweighs (docs/reports/fidelity.md, item 2).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from metairl_jax.types import RunningStats


def interpolate(global_tree, local_tree, step: float):
    """``global + step·(local − global)`` leaf by leaf (step 1 = take ``local``)."""
    return jax.tree.map(lambda g, l: g + step * (l - g), global_tree, local_tree)


def meta_batch_mean(batched_tree):
    """Mean over the leading (meta-batch) axis of every leaf."""
    return jax.tree.map(lambda x: x.mean(axis=0), batched_tree)


def reptile_update(global_tree, batched_local_tree, step: float):
    """One Reptile outer step from a vmapped meta-batch of inner results (B = 1: the paper)."""
    return interpolate(global_tree, meta_batch_mean(batched_local_tree), step)


def transfer_stats(tree, count: float):
    """``tree`` with the count of every ``RunningStats`` in it capped at ``count`` (mean and
    variance kept): the normalisers a transferred policy or reward starts a task with."""

    def cap(x):
        if isinstance(x, RunningStats):
            return x.replace(count=jnp.minimum(x.count, jnp.asarray(count, x.count.dtype)))
        return x

    return jax.tree.map(cap, tree, is_leaf=lambda x: isinstance(x, RunningStats))


def _own_data(end: RunningStats, start: RunningStats) -> RunningStats:
    """The moments of the samples a run merged into ``start`` to reach ``end`` (the inverse of
    ``RunningStats.update``'s parallel-Welford merge)."""
    n = jnp.maximum(end.count - start.count, 1e-8)
    mean = (end.count * end.mean - start.count * start.mean) / n
    delta = mean - start.mean
    m2 = end.var * end.count - start.var * start.count - delta**2 * start.count * n / end.count
    return RunningStats(mean, jnp.maximum(m2 / n, 0.0), n)


def pool_stats(pooled: RunningStats, start: RunningStats, ends: RunningStats) -> RunningStats:
    """``pooled`` with the data of B inner runs merged in: each run started from ``start`` (a
    capped copy of ``pooled``) and ended at ``ends[b]``, so its own samples are the difference.
    The result is the moments of every sample of every run so far, uncapped."""
    own = jax.vmap(_own_data, in_axes=(0, None))(ends, start)
    # the B runs' samples as one set: total count, weighted mean, within + between variance
    n = own.count.sum()
    w = own.count[:, None] / n
    mean = (w * own.mean).sum(0)
    var = (w * (own.var + (own.mean - mean) ** 2)).sum(0)
    return pooled.merge(RunningStats(mean, var, n))
