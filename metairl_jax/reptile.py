"""Reptile (Nichol et al. 2018) on pytrees: θ_G ← θ_G + ε·(mean_b θ_b − θ_G)."""

from __future__ import annotations

import jax


def interpolate(global_tree, local_tree, step: float):
    """``global + step·(local − global)`` leaf by leaf (step 1 = take ``local``)."""
    return jax.tree.map(lambda g, l: g + step * (l - g), global_tree, local_tree)


def meta_batch_mean(batched_tree):
    """Mean over the leading (meta-batch) axis of every leaf."""
    return jax.tree.map(lambda x: x.mean(axis=0), batched_tree)


def reptile_update(global_tree, batched_local_tree, step: float):
    """One Reptile outer step from a vmapped meta-batch of inner results (B = 1: the paper)."""
    return interpolate(global_tree, meta_batch_mean(batched_local_tree), step)
