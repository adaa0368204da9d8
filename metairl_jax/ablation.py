"""Ablations of what transfers: a meta-state with some of its parts freshly initialised, so
that a test-time run shows what each transferred part contributes (``experiments/trace.py
--fresh``; any script can call ``reset_parts`` on a ``MetaState``)."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from metairl_jax.airl import init_reward
from metairl_jax.types import RunningStats

# the reward's observation normaliser (count 0), the whole reward (parameters and normaliser),
# the policy's value head, the policy's log std (to its init), and the count of the policy's
# observation normaliser (mean and variance kept, so the zero-shot policy is unchanged; its
# first update moves them to the test task's statistics, as in single-task AIRL)
PARTS = ("reward_stats", "reward", "value", "log_std", "policy_stats")


def reset_parts(meta_state, parts: tuple[str, ...], acfg, policy, env, key):
    """``meta_state`` with ``parts`` (of ``PARTS``) replaced by freshly initialised ones;
    ``ValueError`` for an unknown part or one this algorithm does not transfer."""
    m = meta_state
    bad = [p for p in parts if p not in PARTS]
    if bad:
        raise ValueError(f"--fresh {bad[0]!r}: choose from {', '.join(PARTS)}")
    k_r, k_p = jax.random.split(key)
    if "reward_stats" in parts:
        m = m.replace(reward=m.reward.replace(obs_stats=RunningStats.create(env.observation_size)))
    if "reward" in parts:
        m = m.replace(reward=init_reward(acfg, env, k_r))
    if "policy_stats" in parts:
        stats = m.policy.obs_stats
        if stats.count.ndim:  # per-task policies (Meta-AIRL): nothing global to forget
            raise ValueError("--fresh policy_stats: this algorithm transfers no global policy")
        fresh_count = RunningStats.create(env.observation_size).count
        m = m.replace(policy=m.policy.replace(obs_stats=stats.replace(count=fresh_count)))
    policy_parts = [(p, leaf) for p, leaf in (("value", "v"), ("log_std", "log_std")) if p in parts]
    if not policy_parts:
        return m
    new = policy.init(k_p).params["params"]
    params = dict(m.policy.params["params"])
    shape = partial(jax.tree.map, jnp.shape)
    for part, leaf in policy_parts:
        if leaf not in params or shape(params[leaf]) != shape(new[leaf]):  # e.g. stacked per task
            raise ValueError(f"--fresh {part}: this algorithm transfers no global policy {leaf!r}")
        params[leaf] = new[leaf]
    return m.replace(policy=m.policy.replace(params={**m.policy.params, "params": params}))
