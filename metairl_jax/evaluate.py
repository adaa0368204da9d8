"""Ground-truth loss of a policy, normalised scores, and the k-shot protocol's metrics."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax import inputs
from metairl_jax.policy import PolicyVars
from metairl_jax.rollout import episode_returns, rollout


def policy_loss(
    policy,
    pvars: PolicyVars,
    env,
    task: Any,
    key: jax.Array,
    *,
    n_episodes: int = 8,
    episodes_per_trial: int = 1,
    deterministic: bool = True,
    context_reward=None,
) -> jax.Array:
    """Ground-truth loss (minus the episode return) of each episode of a trial.

    Runs ``n_episodes`` trials of ``episodes_per_trial`` episodes with the mean action
    (``deterministic``) and averages over trials. ``context_reward``: what a reward-conditioned
    policy reads (``rollout``).

    Returns:
      ``[episodes_per_trial]`` losses; for feed-forward policies use element ``-1`` (= the only).
    """
    inputs.count("n_episodes", n_episodes)
    inputs.count("episodes_per_trial", episodes_per_trial)
    traj = rollout(
        policy,
        pvars,
        env,
        task,
        key,
        n_episodes,
        n_episodes=episodes_per_trial,
        deterministic=deterministic,
        context_reward=context_reward,
    )
    return -episode_returns(traj, env.episode_length).mean(axis=1)


def normalized_score(loss, zero_loss, ref_loss):
    """(L_zero − L) / (L_zero − L_ref): 1 = as good as the reference, 0 = the zero action.

    The one place the score is defined, in float32 as jax computes it. Host numbers (numpy,
    Python) are computed in numpy: the reports' curves are then bit-equal to the rows'
    scores, which a vectorised XLA division need not be (by an ulp)."""
    args = (loss, zero_loss, ref_loss)
    if not all(isinstance(x, (np.ndarray, np.generic, float, int)) for x in args):
        return (zero_loss - loss) / jnp.maximum(zero_loss - ref_loss, 1e-8)
    loss, zero_loss, ref_loss = (np.asarray(x, np.float32) for x in args)
    return (zero_loss - loss) / np.maximum(zero_loss - ref_loss, np.float32(1e-8))
