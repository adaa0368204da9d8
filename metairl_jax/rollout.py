"""Scan-based rollouts: episodes for feed-forward policies, trials for recurrent ones."""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp

from metairl_jax.envs.base import auto_reset_step
from metairl_jax.policy import PolicyVars
from metairl_jax.types import Transition


def rollout(
    policy,
    pvars: PolicyVars,
    env,
    task: Any,
    key: jax.Array,
    n_envs: int,
    *,
    n_episodes: int = 1,
    deterministic: bool = False,
    context_reward=None,
) -> Transition:
    """Runs ``n_envs`` copies of one task for ``n_episodes`` consecutive episodes each.

    Every column starts a trial with a fresh recurrent state; episodes inside it follow one
    another through the auto-reset, the recurrent state carried across their boundaries.
    ``context_reward(obs, action, next_obs, terminated) -> [n_envs]``: the reward estimate a
    reward-conditioned policy (``policy.reward_input``) reads for the previous transition
    (0 at the trial's start), stored as ``prev_reward``.

    Returns:
      Transition with leaves ``[n_episodes·episode_length, n_envs, ...]``.
    """
    length = n_episodes * env.episode_length
    k_reset, k_steps = jax.random.split(key)
    states = jax.vmap(env.reset, in_axes=(0, None))(jax.random.split(k_reset, n_envs), task)
    carry0 = policy.initial_carry(n_envs)
    prev_a0 = jnp.zeros((n_envs, env.action_size))
    prev_d0 = jnp.ones((n_envs,))  # every episode start, the trial's first too, sees d = 1
    reads_reward = getattr(policy, "reward_input", False)
    if reads_reward and context_reward is None:
        raise ValueError("a reward-conditioned policy's rollout needs context_reward")
    prev_r0 = jnp.zeros((n_envs,)) if reads_reward else None
    step_env = jax.vmap(auto_reset_step, in_axes=(None, 0, 0, 0, None))

    def one_step(c, k):
        states, carry, prev_a, prev_d, prev_r = c
        k_act, k_env = jax.random.split(k)
        det = deterministic
        carry, action, log_prob, value = policy.step(
            pvars, carry, states.obs, prev_a, prev_d, k_act, deterministic=det, prev_reward=prev_r
        )
        after, states_next = step_env(env, jax.random.split(k_env, n_envs), states, action, task)
        r_hat = None
        if reads_reward:
            r_hat = jax.lax.stop_gradient(
                context_reward(states.obs, action, after.obs, after.terminated)
            )
        tr = Transition(
            obs=states.obs,
            action=action,
            log_prob=log_prob,
            value=value,
            next_value=jnp.zeros_like(value),
            reward=after.reward,
            next_obs=after.obs,
            terminated=after.terminated,
            truncated=after.truncated,
            prev_action=prev_a,
            prev_done=prev_d,
            prev_reward=prev_r,
        )
        done = after.done.astype(jnp.float32)
        return (states_next, carry, action, done, r_hat), (tr, after.obs)

    (_, carry, last_a, last_d, last_r), (traj, next_obs) = jax.lax.scan(
        one_step, (states, carry0, prev_a0, prev_d0, prev_r0), jax.random.split(k_steps, length)
    )
    if policy.recurrent:
        # Returns run across the trial's episodes: V(s_{t+1}) is the next step's value, and the
        # trial's end is bootstrapped with one more step from the carried hidden state.
        _, _, _, v_last = policy.step(
            pvars, carry, next_obs[-1], last_a, last_d, key, deterministic=True, prev_reward=last_r
        )
        next_value = jnp.concatenate([traj.value[1:], v_last[None]], 0)
    else:
        next_value = jax.vmap(policy.value, in_axes=(None, 0))(pvars, next_obs)
    return traj._replace(next_value=next_value)


def segment_ends(policy, traj: Transition) -> jax.Array:
    """Where the advantage recursion is cut: episode ends (MLP) or the trial's end (GRU)."""
    if policy.recurrent:
        return jnp.zeros_like(traj.terminated).at[-1].set(True)
    return jnp.logical_or(traj.terminated, traj.truncated)


def episode_returns(traj: Transition, episode_length: int) -> jax.Array:
    """Ground-truth return of each of the first ``T // episode_length`` episodes of every
    column: ``[n_episodes, N]``.

    Steps are assigned to episodes by counting the ``terminated | truncated`` flags before
    them, so an episode that terminates early (the MJX divergence guard) ends there and the
    next one starts at its reset, instead of every later episode being shifted by a fixed
    length. Episodes past the first ``n_episodes`` (only an early termination makes them) are
    the rollout's cut-off tail and are not counted.
    """
    r = traj.reward
    n_episodes = r.shape[0] // episode_length
    done = jnp.logical_or(traj.terminated, traj.truncated).astype(jnp.int32)
    episode = jnp.cumsum(done, axis=0) - done  # index of the episode each step belongs to
    one_hot = episode[None] == jnp.arange(n_episodes).reshape(-1, *([1] * episode.ndim))
    return jnp.sum(jnp.where(one_hot, r[None], 0.0), axis=1)
