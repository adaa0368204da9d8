"""Batches that flow between rollouts, learners and demonstrations."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from flax import struct


class Transition(NamedTuple):
    """A rollout batch; every leaf is ``[T, N, ...]`` (time first, parallel envs second).

    ``value`` and ``log_prob`` are the behaviour policy's at collection time; ``next_value`` is
    V of the following step within the same rollout (bootstrapped at the rollout's end).
    ``prev_action``/``prev_done`` are the contextual policy's inputs (a_{t−1}, d_{t−1});
    ``prev_reward`` the reward estimate r̂_{t−1} of a reward-conditioned one (``None`` for the
    others), stored as the policy saw it so PPO/TRPO re-evaluate the same inputs.
    """

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    next_value: jax.Array
    reward: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    truncated: jax.Array
    prev_action: jax.Array
    prev_done: jax.Array
    prev_reward: jax.Array | None = None


class Demos(NamedTuple):
    """Expert demonstrations of one task: leaves ``[K, T, ...]`` (K trajectories of T steps).

    Stacked over tasks, leaves become ``[n_tasks, K, T, ...]``. ``reward`` (the env's
    ground-truth reward) and ``truncated`` (the time limit ended the episode) are for analysis
    and interop (imitation, Minari); no learner reads them. ``None`` where a source lacks them.
    """

    obs: jax.Array
    action: jax.Array
    next_obs: jax.Array
    terminated: jax.Array
    reward: jax.Array | None = None
    truncated: jax.Array | None = None


@struct.dataclass
class RunningStats:
    """Running mean/variance of observations (parallel-Welford merge of batch moments)."""

    mean: jax.Array
    var: jax.Array
    count: jax.Array

    @classmethod
    def create(cls, size: int) -> RunningStats:
        # Explicit dtypes: a weak-typed leaf would change type after one update and re-trace.
        return cls(jnp.zeros((size,)), jnp.ones((size,)), jnp.array(1e-4, jnp.float32))

    def update(self, x: jax.Array) -> RunningStats:
        """Merges the moments of ``x`` (``[..., size]``) into the running ones."""
        x = x.reshape(-1, x.shape[-1])
        return self.merge(RunningStats(x.mean(0), x.var(0), x.shape[0]))

    def merge(self, other: RunningStats) -> RunningStats:
        """The moments of both sets of samples (the parallel-Welford merge)."""
        b_mean, b_var, b_n = other.mean, other.var, other.count
        n = self.count + b_n
        delta = b_mean - self.mean
        mean = self.mean + delta * b_n / n
        m2 = self.var * self.count + b_var * b_n + delta**2 * self.count * b_n / n
        return RunningStats(mean, m2 / n, n)

    def normalize(self, x: jax.Array, clip: float = 10.0) -> jax.Array:
        stats = jax.lax.stop_gradient(self)
        return jnp.clip((x - stats.mean) / jnp.sqrt(stats.var + 1e-8), -clip, clip)
