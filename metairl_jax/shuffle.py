"""``jax.random.permutation(key, n)``, bit for bit, at a fraction of its CPU cost.

jax shuffles by stable key-value sorts of ``arange(n)`` under fresh random 32-bit keys
(``jax._src.random._shuffle``: ⌈3·ln n / ln(2³²−1)⌉ rounds, 2 for PPO's 10,000 steps). XLA's
CPU key-value sort calls its comparator per comparison and took 4.4 of a PPO epoch's 4.6 ms of
shuffling here, while a single-operand uint32 sort is ~4× cheaper: so each round's stable
argsort is done as two such sorts of (16 key bits, 16 position bits) words, low key half first
(an LSD radix sort on two digits), which orders by (key, position) exactly as the stable sort
does. Sizes above 2¹⁶ (positions need more bits) use jax's own. Measurements:
docs/reports/benchmarks.md#cpu-profile-of-one-airl-iteration.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

_MAX = 1 << 16  # positions must fit the low half of a uint32 word


def _rounds(n: int) -> int:
    return int(np.ceil(3 * np.log(max(1, n)) / np.log(np.iinfo(np.uint32).max)))


def stable_argsort_u32(keys: jax.Array) -> jax.Array:
    """The permutation that stable-sorts a 1-D uint32 array (ties keep their order); for
    ``len(keys) <= 2**16``."""
    n = keys.shape[0]
    pos = jnp.arange(n, dtype=jnp.uint32)
    low = lax.sort(((keys & 0xFFFF) << 16) | pos) & 0xFFFF  # by (low half, position)
    high = lax.sort(((keys[low] >> 16) << 16) | pos) & 0xFFFF  # then by high half, stably
    return low[high].astype(jnp.int32)


def permutation(key: jax.Array, n: int) -> jax.Array:
    """Equals ``jax.random.permutation(key, n)`` (int32 indices)."""
    if n > _MAX:
        return jax.random.permutation(key, n)
    x = jnp.arange(n, dtype=jnp.int32)
    for _ in range(_rounds(n)):
        key, subkey = jax.random.split(key)
        x = x[stable_argsort_u32(jax.random.bits(subkey, (n,), jnp.uint32))]
    return x
