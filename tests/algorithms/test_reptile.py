import jax.numpy as jnp
import numpy as np

from metairl_jax.reptile import interpolate, meta_batch_mean, reptile_update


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
