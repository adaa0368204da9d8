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
