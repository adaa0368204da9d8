"""Policies behind one interface, so PPO, AIRL and the rollouts need not know which they run.

A policy is a frozen dataclass (static under jit) with
  * ``init(key) -> PolicyVars``,
  * ``initial_carry(n)`` — the recurrent state at the start of a trial (a dummy for MLPs),
  * ``step(vars, carry, obs, prev_action, prev_done, key, deterministic)`` for ``[N, ...]``
    batches → ``(carry, action, log_prob, value)``,
  * ``distribution(params, obs_stats, obs, prev_action, prev_done)`` for ``[T, N, ...]``
    sequences that each start a trial → ``(mean [T, N, A], log_std [A], value [T, N])``,
  * ``evaluate(params, obs_stats, obs, action, prev_action, prev_done)`` for the same
    sequences → ``(log_prob, entropy, value)`` ``[T, N]``,
  * ``recurrent``: whether returns run across episode boundaries (a trial) or stop at them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from metairl_jax.networks import (
    ActorCritic,
    GRUActorCritic,
    gaussian_entropy,
    gaussian_log_prob,
)
from metairl_jax.types import RunningStats


@struct.dataclass
class PolicyVars:
    """Network parameters plus the observation statistics they were trained with."""

    params: Any
    obs_stats: RunningStats


def _log_prob_entropy_value(dist, action):
    mean, log_std, value = dist
    entropy = jnp.broadcast_to(gaussian_entropy(log_std), value.shape)
    return gaussian_log_prob(mean, log_std, action), entropy, value


def _sample(key, mean, log_std, deterministic: bool):
    if deterministic:
        action = mean
    else:
        action = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    return action, gaussian_log_prob(mean, log_std, action)


@dataclasses.dataclass(frozen=True)
class MLPPolicy:
    """Feed-forward Gaussian policy, 2×32 tanh, state-independent log std, 2×32 value net."""

    obs_size: int
    action_size: int
    hidden: tuple[int, ...] = (32, 32)
    init_log_std: float = 0.0
    recurrent: bool = False

    @property
    def net(self) -> ActorCritic:
        return ActorCritic(self.action_size, self.hidden, self.init_log_std)

    def init(self, key: jax.Array) -> PolicyVars:
        params = self.net.init(key, jnp.zeros((self.obs_size,)))
        return PolicyVars(params, RunningStats.create(self.obs_size))

    def initial_carry(self, n: int) -> jax.Array:
        return jnp.zeros((n, 1))

    def value(self, pvars: PolicyVars, obs: jax.Array) -> jax.Array:
        return self.net.apply(pvars.params, pvars.obs_stats.normalize(obs))[2]

    def step(self, pvars, carry, obs, prev_action, prev_done, key, deterministic=False):
        mean, log_std, value = self.net.apply(pvars.params, pvars.obs_stats.normalize(obs))
        action, log_prob = _sample(key, mean, log_std, deterministic)
        return carry, action, log_prob, value

    def distribution(self, params, obs_stats, obs, prev_action, prev_done):
        return self.net.apply(params, obs_stats.normalize(obs))

    def evaluate(self, params, obs_stats, obs, action, prev_action, prev_done):
        return _log_prob_entropy_value(
            self.distribution(params, obs_stats, obs, prev_action, prev_done), action
        )


@dataclasses.dataclass(frozen=True)
class GRUPolicy:
    """RL²-style contextual policy: input (s_t, a_{t−1}, d_{t−1}), never rewards.

    The hidden state is carried across the episodes of a trial and reset only when a new trial
    starts (``initial_carry``): the policy can infer the task from the dynamics it has seen.
    """

    obs_size: int
    action_size: int
    embed: tuple[int, ...] = (32, 16)
    hidden_size: int = 16
    init_log_std: float = 0.0
    recurrent: bool = True
    unroll: int = 1  # lax.scan unrolling of back-propagation through time

    @property
    def net(self) -> GRUActorCritic:
        return GRUActorCritic(self.action_size, self.embed, self.hidden_size, self.init_log_std)

    def init(self, key: jax.Array) -> PolicyVars:
        params = self.net.init(
            key,
            jnp.zeros((self.hidden_size,)),
            jnp.zeros((self.obs_size,)),
            jnp.zeros((self.action_size,)),
            jnp.zeros(()),
        )
        return PolicyVars(params, RunningStats.create(self.obs_size))

    def initial_carry(self, n: int) -> jax.Array:
        return jnp.zeros((n, self.hidden_size))

    def step(self, pvars, carry, obs, prev_action, prev_done, key, deterministic=False):
        h, mean, log_std, value = self.net.apply(
            pvars.params, carry, pvars.obs_stats.normalize(obs), prev_action, prev_done
        )
        action, log_prob = _sample(key, mean, log_std, deterministic)
        return h, action, log_prob, value

    def distribution(self, params, obs_stats, obs, prev_action, prev_done):
        """Back-propagation through time over whole ``[T, N]`` trials from a zero hidden state."""

        def one_step(h, xs):
            o, pa, pd = xs
            h, mean, log_std, value = self.net.apply(params, h, obs_stats.normalize(o), pa, pd)
            return h, (mean, value)

        h0 = self.initial_carry(obs.shape[1])
        _, (mean, value) = jax.lax.scan(
            one_step, h0, (obs, prev_action, prev_done), unroll=self.unroll
        )
        return mean, params["params"]["log_std"], value

    def evaluate(self, params, obs_stats, obs, action, prev_action, prev_done):
        return _log_prob_entropy_value(
            self.distribution(params, obs_stats, obs, prev_action, prev_done), action
        )


def make_policy(
    kind: str, obs_size: int, action_size: int, init_log_std: float = 0.0, unroll: int = 1
):
    if kind == "mlp":
        return MLPPolicy(obs_size, action_size, init_log_std=init_log_std)
    if kind == "gru":
        return GRUPolicy(obs_size, action_size, init_log_std=init_log_std, unroll=unroll)
    raise ValueError(f"unknown policy kind {kind!r}; valid: mlp, gru")
