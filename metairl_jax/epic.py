"""EPIC: the Equivalent-Policy Invariant Comparison pseudometric between reward functions
(Gleave, Dennis, Legg, Russell & Leike 2021, "Quantifying Differences in Reward Functions").

A reward's canonically shaped form removes potential shaping:

    C(R)(s, a, s') = R(s, a, s') + E[γ R(s', A, S') − R(s, A, S') − γ R(S, A, S')],

S, S' ~ D_S and A ~ D_A independent; EPIC is the Pearson distance √((1 − ρ) / 2) of C(R_A)
and C(R_B) over transitions (s, a, s') ~ D. It is 0 for rewards that differ by potential
shaping and a positive scale (they induce the same optimal policies in every MDP with those
transitions) and 1 for R and −R, and needs no policy optimisation. This is the paper's
sample-based estimate: the expectations are means over ``m`` drawn (A, S') pairs, S' being the
state samples in another order so that both state means are over one sample (which makes the
shaping cancel exactly, not only in expectation).

``reward(obs, action, next_obs) -> [N]`` is any batched reward: an env's ground truth, an AIRL
reward net's f or g. Everything is jnp, jittable and vmappable over reward parameters.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

Reward = Callable[[jax.Array, jax.Array, jax.Array], jax.Array]


def canonicalize(
    reward: Reward,
    obs: jax.Array,
    action: jax.Array,
    next_obs: jax.Array,
    state_samples: jax.Array,
    action_samples: jax.Array,
    *,
    gamma: float,
    key: jax.Array,
) -> jax.Array:
    """C(R) on the transitions ``obs, action, next_obs [N, ...]``, its expectations over
    ``state_samples [M, obs]`` and ``action_samples [M, act]`` (D_S and D_A)."""
    m = state_samples.shape[0]
    s_next = state_samples[jax.random.permutation(key, m)]  # S' ~ D_S, independent of S

    def mean_from(x):  # E_{A,S'}[R(x, A, S')] for each row of x: [N]
        n = x.shape[0]
        xs = jnp.repeat(x, m, axis=0)
        r = reward(xs, jnp.tile(action_samples, (n, 1)), jnp.tile(s_next, (n, 1)))
        return r.reshape(n, m).mean(axis=1)

    all_mean = reward(state_samples, action_samples, s_next).mean()  # E[R(S, A, S')]
    return (
        reward(obs, action, next_obs)
        + gamma * mean_from(next_obs)
        - mean_from(obs)
        - gamma * all_mean
    )


def pearson_distance(x: jax.Array, y: jax.Array) -> jax.Array:
    """√((1 − ρ(x, y)) / 2) ∈ [0, 1]; 0.5 (ρ = 0) when either side is constant."""
    x, y = x - x.mean(), y - y.mean()
    denom = jnp.sqrt((x * x).sum() * (y * y).sum())
    rho = jnp.where(denom > 0, (x * y).sum() / jnp.maximum(denom, 1e-30), 0.0)
    return jnp.sqrt(jnp.clip(1.0 - rho, 0.0, 2.0) / 2.0)


def epic_distance(
    reward_a: Reward,
    reward_b: Reward,
    obs: jax.Array,
    action: jax.Array,
    next_obs: jax.Array,
    *,
    state_samples: jax.Array,
    action_samples: jax.Array,
    gamma: float,
    key: jax.Array,
) -> jax.Array:
    """EPIC distance of two rewards on the coverage transitions ``obs, action, next_obs``, the
    canonicalisation's D_S and D_A given by the samples (both rewards see the same ones)."""
    ca = canonicalize(
        reward_a, obs, action, next_obs, state_samples, action_samples, gamma=gamma, key=key
    )
    cb = canonicalize(
        reward_b, obs, action, next_obs, state_samples, action_samples, gamma=gamma, key=key
    )
    return pearson_distance(ca, cb)


# The coverage distribution of ``ground_truth_distance`` (docs/epic.md says why).
COVERAGE_TRANSITIONS = 512
COVERAGE_SAMPLES = 128
ACTION_BOX_SCALE = 2.0


def coverage(
    env, task, demos, key: jax.Array, n: int = COVERAGE_TRANSITIONS, m: int = COVERAGE_SAMPLES
):
    """EPIC's distributions for one task, from its demos ``[K, T]``: D_S the demos' states;
    D_A uniform on the box ``ACTION_BOX_SCALE`` × the demos' largest |action| per dimension;
    the evaluated transitions D: ``n`` demo states, half with their expert action and half
    with a D_A action, s' from the env's dynamics (``env.reward_model``). Returns
    ``(obs, action, next_obs, state_samples, action_samples)``."""
    states = demos.obs.reshape(-1, demos.obs.shape[-1])
    actions = demos.action.reshape(-1, demos.action.shape[-1])
    box = ACTION_BOX_SCALE * jnp.max(jnp.abs(actions), axis=0) + 1e-6
    k_s, k_a, k_d, k_u = jax.random.split(key, 4)
    state_samples = states[jax.random.randint(k_s, (m,), 0, states.shape[0])]
    action_samples = jax.random.uniform(k_a, (m, box.shape[0]), minval=-box, maxval=box)
    idx = jax.random.randint(k_d, (n,), 0, states.shape[0])
    uniform = jax.random.uniform(k_u, (n, box.shape[0]), minval=-box, maxval=box)
    action = jnp.where((jnp.arange(n) < n // 2)[:, None], actions[idx], uniform)
    obs = states[idx]
    _, next_obs = env.reward_model(obs, action, task)
    return obs, action, next_obs, state_samples, action_samples


def ground_truth_distance(env, task, demos, reward: Reward, gamma: float, key: jax.Array):
    """EPIC distance of a learned ``reward(obs, action, next_obs)`` to ``env``'s true reward on
    ``task``, over ``coverage(env, task, demos)``; needs ``env.reward_model``."""
    k_cov, k_perm = jax.random.split(key)
    cov = coverage(env, task, demos, k_cov)

    def truth(obs, action, next_obs):
        return env.reward_model(obs, action, task)[0]

    obs, action, next_obs, state_samples, action_samples = cov
    return epic_distance(
        truth,
        reward,
        obs,
        action,
        next_obs,
        state_samples=state_samples,
        action_samples=action_samples,
        gamma=gamma,
        key=k_perm,
    )


def has_ground_truth(env) -> bool:
    """Whether EPIC to the true reward is defined for ``env`` (its state is its observation)."""
    return hasattr(env, "reward_model")
