import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax.reptile import (
    interpolate,
    meta_batch_mean,
    pool_stats,
    reptile_update,
    transfer_stats,
)
from metairl_jax.types import RunningStats


def test_reptile_on_toy_pytree():
    g = {"w": jnp.array([0.0, 1.0]), "b": {"c": jnp.array(2.0)}}
    local = {"w": jnp.array([[1.0, 1.0], [3.0, 3.0]]), "b": {"c": jnp.array([4.0, 0.0])}}
    m = meta_batch_mean(local)
    np.testing.assert_allclose(m["w"], [2.0, 2.0])
    new = reptile_update(g, local, 0.25)
    np.testing.assert_allclose(new["w"], [0.5, 1.25])  # 0 + .25·(2 − 0), 1 + .25·(2 − 1)
    np.testing.assert_allclose(new["b"]["c"], 2.0)  # mean 2 = global: no move
    full = interpolate(g, {"w": jnp.array([5.0, 5.0]), "b": {"c": jnp.array(1.0)}}, 1.0)
    np.testing.assert_allclose(full["w"], [5.0, 5.0])


def test_transfer_stats_caps_the_count_and_keeps_mean_and_var():
    from metairl_jax.reptile import transfer_stats
    from metairl_jax.types import RunningStats

    big = RunningStats(jnp.array([1.0, 2.0]), jnp.array([3.0, 4.0]), jnp.array(1e6))
    fresh = RunningStats.create(2)
    tree = {"a": big, "b": {"c": fresh, "w": jnp.ones(3)}}
    out = transfer_stats(tree, 2000.0)
    assert float(out["a"].count) == 2000.0  # capped
    np.testing.assert_array_equal(out["a"].mean, big.mean)
    np.testing.assert_array_equal(out["a"].var, big.var)
    assert float(out["b"]["c"].count) == float(fresh.count)  # below the cap: untouched
    np.testing.assert_array_equal(out["b"]["w"], jnp.ones(3))
    # with the cap, one batch of the new task's statistics moves the mean halfway
    batch = jnp.full((2000, 2), 11.0)
    np.testing.assert_allclose(out["a"].update(batch).mean, [6.0, 6.5], rtol=1e-6)


def test_pooled_stats_are_the_moments_of_every_task_s_data():
    """Two meta-iterations of two inner runs each (B = 2), every run starting from the pooled
    normaliser capped at 50 samples and merging its own batches: the pooled result equals the
    mean and variance of all 4 runs' samples concatenated, and its count is their number."""
    rng = np.random.default_rng(0)
    pooled = RunningStats.create(3)
    seen = []
    for _ in range(2):
        start = transfer_stats(pooled, 50.0)
        ends = []
        for b in range(2):
            end = start
            for _ in range(3):  # three batches of one task, with its own offset and scale
                x = rng.normal(5.0 * b - 2.0, 0.5 + b, size=(40, 3)).astype(np.float32)
                end, _ = end.update(jnp.asarray(x)), seen.append(x)
            ends.append(end)
        ends = jax.tree.map(lambda *xs: jnp.stack(xs), *ends)
        pooled = pool_stats(pooled, start, ends)
    data = np.concatenate(seen)
    np.testing.assert_allclose(pooled.count, data.shape[0] + 1e-4, rtol=1e-6)
    np.testing.assert_allclose(pooled.mean, data.mean(0), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(pooled.var, data.var(0), rtol=1e-3)
