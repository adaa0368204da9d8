"""PPO experts on the ground-truth reward: ``jit(vmap(vmap(train)))(seed_keys, tasks)``.

The same trainer reoptimises a fresh policy on a learned reward (the paper's Table 1) when
given ``reward_fn(reward_vars, traj) -> [T, N]``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax

from metairl_jax.checks import positive
from metairl_jax.evaluate import policy_loss
from metairl_jax.policy import MLPPolicy
from metairl_jax.ppo import PPOConfig, PPOState, init_ppo_state, ppo_update
from metairl_jax.rollout import episode_returns, rollout


@dataclasses.dataclass(frozen=True)
class ExpertConfig:
    """PPO expert: ``iterations`` batches of ``ppo.n_envs`` whole episodes each."""

    # Cheap enough for the quick preset on a laptop CPU; short of the optimum on Friction's
    # low κ, so the paper presets use a wider batch (docs/protocol.md, the experts). lr decays
    # linearly to 0 over the budget.
    ppo: PPOConfig = PPOConfig(n_envs=32, lr=3e-3, update_epochs=4, num_minibatches=8)
    iterations: int = 300
    eval_episodes: int = 8
    init_log_std: float = -0.5
    # PPO runs per task, each from its own seed; the one with the lowest ground-truth loss is
    # the demonstrator (a demonstrator may be chosen on the true reward). One PPO run at the
    # paper's budget lands below 0.98 of the optimum on a few low-κ Friction tasks.
    restarts: int = 1

    @property
    def annealed_ppo(self) -> PPOConfig:
        return dataclasses.replace(self.ppo, anneal_iterations=self.iterations)

    def steps_per_iteration(self, env) -> int:
        return self.ppo.n_envs * env.episode_length

    def check(self, label: str = "expert") -> None:
        positive(f"{label}.iterations", self.iterations)
        positive(f"{label}.restarts", self.restarts)
        self.ppo.check(label)


def expert_policy(cfg: ExpertConfig, env) -> MLPPolicy:
    return MLPPolicy(env.observation_size, env.action_size, init_log_std=cfg.init_log_std)


def make_expert(cfg: ExpertConfig, env, reward_fn=None):
    """Builds the pieces of a chunked PPO run, each jittable and vmappable: the triple
    ``(init(key) -> PPOState, chunk(state, task, key, n, reward_vars=None) -> (state,
    metrics [n]), final_loss(state, task, key) -> deterministic loss)``.
    """
    init, steps, final_loss = make_expert_steps(cfg, env, reward_fn)

    def chunk(state: PPOState, task: Any, key: jax.Array, n: int, reward_vars=None):
        return steps(state, task, jax.random.split(key, n), reward_vars)

    return init, chunk, final_loss


def make_expert_steps(cfg: ExpertConfig, env, reward_fn=None):
    """``make_expert``'s triple with ``steps(state, task, keys [n], reward_vars=None)``, one
    PPO iteration per key, in place of ``chunk``: a run in pieces (Table 1's checkpointed
    reoptimisation) takes each iteration's key from one split of the run's key, so where it
    is cut changes no key."""
    policy = expert_policy(cfg, env)
    ppo_cfg = cfg.annealed_ppo

    def init(key):
        return init_ppo_state(ppo_cfg, policy.init(key))

    def iteration(state: PPOState, task: Any, key: jax.Array, reward_vars):
        k_roll, k_upd = jax.random.split(key)
        traj = rollout(policy, state.policy, env, task, k_roll, ppo_cfg.n_envs)
        rewards = traj.reward if reward_fn is None else reward_fn(reward_vars, traj)
        state, metrics = ppo_update(ppo_cfg, policy, state, traj, rewards, k_upd)
        metrics["loss"] = -episode_returns(traj, env.episode_length).mean()
        return state, metrics

    def steps(state: PPOState, task: Any, keys: jax.Array, reward_vars=None):
        return jax.lax.scan(lambda s, k: iteration(s, task, k, reward_vars), state, keys)

    def final_loss(state: PPOState, task: Any, key: jax.Array):
        return policy_loss(policy, state.policy, env, task, key, n_episodes=cfg.eval_episodes)[-1]

    return init, steps, final_loss


def make_expert_train(cfg: ExpertConfig, env, reward_fn=None):
    """``train(key, task, reward_vars=None) -> (PPOState, metrics)`` in one call.

    ``metrics["loss"]`` is ``[iterations]`` (stochastic batch loss); ``metrics["eval_loss"]``
    the final deterministic ground-truth loss.
    """
    init, chunk, final_loss = make_expert(cfg, env, reward_fn)

    def train(key: jax.Array, task: Any, reward_vars=None):
        k_init, k_iter, k_eval = jax.random.split(key, 3)
        state, metrics = chunk(init(k_init), task, k_iter, cfg.iterations, reward_vars)
        metrics["eval_loss"] = final_loss(state, task, k_eval)
        return state, metrics

    return train
