"""PPO: GAE, clipped surrogate, value loss, minibatch epochs as scans.

The reward is an argument of ``ppo_update`` (an array aligned with the batch), so the same
update trains experts (ground-truth reward), AIRL's generator (learned reward) and the
reoptimised policies of Table 1.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct

from metairl_jax.checks import positive
from metairl_jax.policy import PolicyVars
from metairl_jax.rollout import segment_ends
from metairl_jax.shuffle import permutation
from metairl_jax.types import Transition


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters; the paper's expert uses clip 0.1 and entropy coefficient 0.01."""

    n_envs: int = 32
    lr: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_eps: float = 0.1
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    update_epochs: int = 10
    num_minibatches: int = 4
    # > 0: the learning rate decays linearly to 0 over this many PPO iterations (experts and
    # reoptimisation, which have a fixed budget); 0: constant (AIRL's generator).
    anneal_iterations: int = 0
    # PPO2-style value clipping to ``clip_eps`` around the old value. With returns of tens
    # (MuJoCo) it caps how far V moves per batch and stalls learning: the MJX presets turn it
    # off and scale rewards instead (brax's ``reward_scaling``).
    clip_value: bool = True
    reward_scale: float = 1.0

    def check(self, label: str) -> None:
        for name in ("n_envs", "num_minibatches", "update_epochs"):
            positive(f"{label}.ppo.{name}", getattr(self, name))
        if self.lr <= 0:
            raise ValueError(f"{label}.ppo.lr must be positive, got {self.lr}")


@struct.dataclass
class PPOState:
    policy: PolicyVars
    opt_state: Any


def make_optimizer(cfg: PPOConfig) -> optax.GradientTransformation:
    lr = cfg.lr
    if cfg.anneal_iterations > 0:
        n_updates = cfg.anneal_iterations * cfg.update_epochs * cfg.num_minibatches
        lr = optax.linear_schedule(cfg.lr, 0.0, n_updates)
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(lr, eps=1e-5))


def init_ppo_state(cfg: PPOConfig, pvars: PolicyVars) -> PPOState:
    return PPOState(pvars, make_optimizer(cfg).init(pvars.params))


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    terminated: jax.Array,
    ends: jax.Array,
    *,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Generalised advantage estimation over ``[T, N]`` arrays.

    δ_t = r_t + γ(1 − term_t)V(s_{t+1}) − V(s_t); A_t = δ_t + γλ(1 − end_t)A_{t+1}. A
    truncated step is an ``end`` but not ``terminated``: it still bootstraps from V(s').

    Returns:
      (advantages, value targets), both ``[T, N]``.
    """
    not_term = 1.0 - terminated.astype(rewards.dtype)
    cont = 1.0 - ends.astype(rewards.dtype)
    deltas = rewards + gamma * not_term * next_values - values

    def back(acc, xs):
        d, c = xs
        acc = d + gamma * lam * c * acc
        return acc, acc

    _, adv = jax.lax.scan(back, jnp.zeros_like(deltas[0]), (deltas, cont), reverse=True)
    return adv, adv + values


def ppo_loss(params, obs_stats, policy, mb: dict, cfg: PPOConfig):
    """Clipped-surrogate loss of one minibatch (leaves ``[T, M, ...]``)."""
    log_prob, entropy, value = policy.evaluate(
        params,
        obs_stats,
        mb["obs"],
        mb["action"],
        mb["prev_action"],
        mb["prev_done"],
        prev_reward=mb.get("prev_reward"),
    )
    adv = mb["adv"]
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    ratio = jnp.exp(log_prob - mb["log_prob"])
    clipped = jnp.clip(ratio, 1 - cfg.clip_eps, 1 + cfg.clip_eps)
    pg_loss = -jnp.minimum(ratio * adv, clipped * adv).mean()
    v_loss = (value - mb["target"]) ** 2
    if cfg.clip_value:
        v_clipped = mb["value"] + jnp.clip(value - mb["value"], -cfg.clip_eps, cfg.clip_eps)
        v_loss = jnp.maximum(v_loss, (v_clipped - mb["target"]) ** 2)
    v_loss = 0.5 * v_loss.mean()
    ent = entropy.mean()
    total = pg_loss + cfg.vf_coef * v_loss - cfg.ent_coef * ent
    return total, {"pg_loss": pg_loss, "v_loss": v_loss, "entropy": ent}


def _minibatches(policy, key, data: dict, n: int) -> dict:
    """Splits ``[T, N]`` data into ``n`` shuffled minibatches (leading axis ``n``).

    Feed-forward policies shuffle single steps; recurrent ones shuffle whole trials (columns),
    keeping time intact for back-propagation through time.
    """
    if policy.recurrent:
        perm = permutation(key, data["obs"].shape[1])

        def split(x):
            x = jnp.take(x, perm, axis=1)
            x = x.reshape(x.shape[0], n, -1, *x.shape[2:])
            return jnp.swapaxes(x, 0, 1)

        return jax.tree.map(split, data)
    flat = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), data)
    perm = permutation(key, flat["obs"].shape[0])  # = jax.random.permutation, faster
    return jax.tree.map(lambda x: jnp.take(x, perm, axis=0).reshape(n, 1, -1, *x.shape[1:]), flat)


def advantages(cfg: PPOConfig, policy, traj: Transition, rewards: jax.Array):
    """``gae`` on a rollout batch with ``cfg``'s reward scale, discount and λ, cut where the
    policy's returns end (episodes, or the GRU's trial)."""
    return gae(
        rewards * cfg.reward_scale,
        traj.value,
        traj.next_value,
        traj.terminated,
        segment_ends(policy, traj),
        gamma=cfg.gamma,
        lam=cfg.gae_lambda,
    )


def ppo_update(
    cfg: PPOConfig, policy, state: PPOState, traj: Transition, rewards: jax.Array, key: jax.Array
) -> tuple[PPOState, dict]:
    """Several epochs of minibatch PPO on one batch; then folds its observations into the stats.

    Args:
      traj: the batch, ``[T, N]``, collected by ``state.policy``.
      rewards: the reward to optimise, ``[T, N]`` (ground truth or learned).
    """
    adv, target = advantages(cfg, policy, traj, rewards)
    data = {
        "obs": traj.obs,
        "action": traj.action,
        "prev_action": traj.prev_action,
        "prev_done": traj.prev_done,
        "prev_reward": traj.prev_reward,  # None unless the policy reads rewards
        "log_prob": traj.log_prob,
        "value": traj.value,
        "adv": adv,
        "target": target,
    }
    opt = make_optimizer(cfg)
    obs_stats = state.policy.obs_stats
    grad_fn = jax.value_and_grad(ppo_loss, has_aux=True)

    def mb_step(c, mb):
        params, opt_state = c
        (loss, aux), grads = grad_fn(params, obs_stats, policy, mb, cfg)
        updates, opt_state = opt.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), dict(ppo_loss=loss, **aux)

    def epoch(c, k):
        return jax.lax.scan(mb_step, c, _minibatches(policy, k, data, cfg.num_minibatches))

    (params, opt_state), metrics = jax.lax.scan(
        epoch,
        (state.policy.params, state.opt_state),
        jax.random.split(key, cfg.update_epochs),
    )
    new_policy = PolicyVars(params, obs_stats.update(traj.obs))
    return PPOState(new_policy, opt_state), jax.tree.map(lambda m: m[-1].mean(), metrics)
