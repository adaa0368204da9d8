"""Episode returns are accumulated by episode, not by fixed-length slices."""

import jax.numpy as jnp
import numpy as np

from metairl_jax.rollout import episode_returns
from metairl_jax.types import Transition


def _traj(reward, terminated, truncated):
    z = jnp.zeros_like(reward)
    return Transition(z, z, z, z, z, reward, z, terminated, truncated, z, z)


def test_episode_returns_follow_an_early_termination():
    # two columns, episodes of 4 steps, 8 steps each. Column 0 runs two full episodes; column 1
    # terminates after 2 steps (the divergence guard), so its second episode is steps 2–5 and
    # steps 6–7 are a cut-off third one that must not count.
    r = jnp.array([[1, 1], [2, 2], [3, 3], [4, 4], [5, 5], [6, 6], [7, 7], [8, 8]], jnp.float32)
    term = jnp.zeros((8, 2), bool).at[1, 1].set(True)
    trunc = jnp.zeros((8, 2), bool).at[3, 0].set(True).at[7, 0].set(True).at[5, 1].set(True)
    ret = episode_returns(_traj(r, term, trunc), 4)
    np.testing.assert_allclose(ret[:, 0], [1 + 2 + 3 + 4, 5 + 6 + 7 + 8])
    # (fixed-length slicing gave column 1 the sums of steps 0–3 and 4–7: 10 and 26)
    np.testing.assert_allclose(ret[:, 1], [1 + 2, 3 + 4 + 5 + 6])


def test_episode_returns_of_fixed_length_episodes_are_slices():
    r = jnp.arange(12, dtype=jnp.float32).reshape(12, 1)
    trunc = jnp.zeros((12, 1), bool).at[jnp.array([2, 5, 8, 11])].set(True)
    ret = episode_returns(_traj(r, jnp.zeros_like(trunc), trunc), 3)
    np.testing.assert_allclose(ret[:, 0], r.reshape(4, 3).sum(1))
