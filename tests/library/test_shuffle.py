"""The faster shuffle is jax's permutation bit for bit (PPO's minibatches, hence every
result, are unchanged by it), ties included."""

import jax
import numpy as np
import pytest

from metairl_jax.shuffle import permutation, stable_argsort_u32


@pytest.mark.parametrize("n", [1, 2, 7, 500, 10_000, 65_536, 70_000])
def test_permutation_equals_jax_random_permutation(n):
    fast = jax.jit(permutation, static_argnums=1)
    for seed in range(3):
        key = jax.random.PRNGKey(seed * 7919 + n)
        want = np.asarray(jax.random.permutation(key, n))
        got = np.asarray(fast(key, n))
        assert got.dtype == want.dtype and np.array_equal(got, want), (n, seed)


def test_stable_argsort_keeps_the_order_of_equal_keys():
    rng = np.random.default_rng(0)
    keys = (rng.integers(0, 6, 3000) * (2**32 // 7)).astype(np.uint32)  # many ties, high bits
    keys[::5] = rng.integers(0, 2**32, keys[::5].size, dtype=np.uint64).astype(np.uint32)
    np.testing.assert_array_equal(stable_argsort_u32(keys), np.argsort(keys, kind="stable"))
