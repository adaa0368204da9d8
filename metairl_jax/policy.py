"""Policies behind one interface, so PPO, AIRL and the rollouts need not know which they run.

A policy is a frozen dataclass (static under jit) with
  * ``init(key) -> PolicyVars``,
  * ``initial_carry(n)`` — the recurrent state at the start of a trial (a dummy for MLPs),
  * ``step(vars, carry, obs, prev_action, prev_done, key, deterministic, prev_reward)`` for
    ``[N, ...]`` batches → ``(carry, action, log_prob, value)``,
  * ``distribution(params, obs_stats, obs, prev_action, prev_done, prev_reward)`` for
    ``[T, N, ...]`` sequences that each start a trial → ``(mean [T, N, A], log_std [A],
    value [T, N])``,
  * ``evaluate(params, obs_stats, obs, action, prev_action, prev_done, prev_reward)`` for the
    same sequences → ``(log_prob, entropy, value)`` ``[T, N]``,
  * ``recurrent``: whether returns run across episode boundaries (a trial) or stop at them,
  * ``reward_input``: whether it reads r̂_{t−1} (``prev_reward``; ``None`` for the others).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from metairl_jax.networks import (
    ActorCritic,
    AttentionActorCritic,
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


class _Policy:
    """What every policy shares: ``evaluate`` from its ``distribution``."""

    def evaluate(self, params, obs_stats, obs, action, prev_action, prev_done, *, prev_reward=None):
        return _log_prob_entropy_value(
            self.distribution(params, obs_stats, obs, prev_action, prev_done, prev_reward), action
        )


@dataclasses.dataclass(frozen=True)
class MLPPolicy(_Policy):
    """Feed-forward Gaussian policy, 2×32 tanh, state-independent log std, 2×32 value net."""

    obs_size: int
    action_size: int
    hidden: tuple[int, ...] = (32, 32)
    init_log_std: float = 0.0
    recurrent: bool = False
    reward_input: bool = False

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

    def step(self, pvars, carry, obs, prev_action, prev_done, key, *, deterministic=False,
             prev_reward=None):  # fmt: skip
        mean, log_std, value = self.net.apply(pvars.params, pvars.obs_stats.normalize(obs))
        action, log_prob = _sample(key, mean, log_std, deterministic)
        return carry, action, log_prob, value

    def distribution(self, params, obs_stats, obs, prev_action, prev_done, prev_reward=None):
        return self.net.apply(params, obs_stats.normalize(obs))


class _ContextualPolicy(_Policy):
    """A trial-based policy: ``step`` applies its net's ``STEP_METHOD`` to the carried context
    (a GRU state, an attention cache) and samples."""

    STEP_METHOD: str | None = None  # the net's method for one step (None: __call__)

    def step(self, pvars, carry, obs, prev_action, prev_done, key, *, deterministic=False,
             prev_reward=None):  # fmt: skip
        method = {} if self.STEP_METHOD is None else {"method": self.STEP_METHOD}
        carry, mean, log_std, value = self.net.apply(
            pvars.params,
            carry,
            pvars.obs_stats.normalize(obs),
            prev_action,
            prev_done,
            _checked_reward(self, prev_reward),
            **method,
        )
        action, log_prob = _sample(key, mean, log_std, deterministic)
        return carry, action, log_prob, value


@dataclasses.dataclass(frozen=True)
class GRUPolicy(_ContextualPolicy):
    """RL²-style contextual policy: input (s_t, a_{t−1}, d_{t−1}), no rewards (the paper's
    Meta-RNN) unless ``reward_input``: then also r̂_{t−1}, a learned reward's estimate for the
    previous transition (the paper's "Utilizing Past Rewards").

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
    reward_input: bool = False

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
            _dummy_reward(self.reward_input, ()),
        )
        return PolicyVars(params, RunningStats.create(self.obs_size))

    def initial_carry(self, n: int) -> jax.Array:
        return jnp.zeros((n, self.hidden_size))

    def distribution(self, params, obs_stats, obs, prev_action, prev_done, prev_reward=None):
        """Back-propagation through time over whole ``[T, N]`` trials from a zero hidden state."""
        prev_reward = _checked_reward(self, prev_reward)

        def one_step(h, xs):
            o, pa, pd, pr = xs
            h, mean, log_std, value = self.net.apply(params, h, obs_stats.normalize(o), pa, pd, pr)
            return h, (mean, value)

        h0 = self.initial_carry(obs.shape[1])
        _, (mean, value) = jax.lax.scan(
            one_step, h0, (obs, prev_action, prev_done, prev_reward), unroll=self.unroll
        )
        return mean, params["params"]["log_std"], value


@dataclasses.dataclass(frozen=True)
class AttentionPolicy(_ContextualPolicy):
    """SNAIL-style contextual policy (``networks.AttentionActorCritic``): causal attention over
    the trial's steps so far instead of a GRU's hidden state; the same inputs as ``GRUPolicy``.

    ``context_length``: the longest trial it runs (its key/value cache has one more slot, for
    the rollout's bootstrap step). Whole trials are one batched attention in ``distribution``,
    no scan over time; a rollout step attends to the cache (O(T) per step).
    """

    obs_size: int
    action_size: int
    context_length: int
    embed: int = 32
    key_size: int = 16
    init_log_std: float = 0.0
    recurrent: bool = True
    reward_input: bool = False

    STEP_METHOD = "step"

    @property
    def net(self) -> AttentionActorCritic:
        return AttentionActorCritic(self.action_size, self.embed, self.key_size, self.init_log_std)

    def init(self, key: jax.Array) -> PolicyVars:
        params = self.net.init(
            key,
            jnp.zeros((1, 1, self.obs_size)),
            jnp.zeros((1, 1, self.action_size)),
            jnp.zeros((1, 1)),
            _dummy_reward(self.reward_input, (1, 1)),
            method="sequence",
        )
        return PolicyVars(params, RunningStats.create(self.obs_size))

    def initial_carry(self, n: int):
        length = self.context_length + 1
        return (
            jnp.zeros((n, length, self.key_size)),
            jnp.zeros((n, length, self.embed)),
            jnp.zeros((n, self.embed)),
            jnp.zeros((n,), jnp.int32),
        )

    def distribution(self, params, obs_stats, obs, prev_action, prev_done, prev_reward=None):
        return self.net.apply(
            params,
            obs_stats.normalize(obs),
            prev_action,
            prev_done,
            _checked_reward(self, prev_reward),
            method="sequence",
        )


def _dummy_reward(reward_input: bool, shape):
    return jnp.zeros(shape) if reward_input else None


def _checked_reward(policy, prev_reward):
    """The r̂ input a policy reads: required when it conditions on rewards, else dropped."""
    if not policy.reward_input:
        return None
    if prev_reward is None:
        raise ValueError(
            f"{type(policy).__name__} conditions on rewards: pass prev_reward (the rollout's "
            "context_reward)"
        )
    return prev_reward


POLICY_KINDS = ("mlp", "gru", "attention")
RECURRENT_KINDS = ("gru", "attention")  # trial-based: returns and minibatches span a trial


def make_policy(
    kind: str,
    obs_size: int,
    action_size: int,
    *,
    init_log_std: float = 0.0,
    unroll: int = 1,
    reward_input: bool = False,
    context_length: int = 0,
):
    """A policy by kind; ``context_length`` (the trial's steps) is the attention's cache."""
    if kind == "mlp" and not reward_input:
        return MLPPolicy(obs_size, action_size, init_log_std=init_log_std)
    if kind == "gru":
        return GRUPolicy(
            obs_size,
            action_size,
            init_log_std=init_log_std,
            unroll=unroll,
            reward_input=reward_input,
        )
    if kind == "attention":
        if context_length <= 0:
            raise ValueError("an attention policy needs its trial length (context_length > 0)")
        return AttentionPolicy(
            obs_size,
            action_size,
            context_length,
            init_log_std=init_log_std,
            reward_input=reward_input,
        )
    if kind == "mlp":
        raise ValueError("a feed-forward policy has no context to put a reward in")
    raise ValueError(f"unknown policy kind {kind!r}; valid: {', '.join(POLICY_KINDS)}")
