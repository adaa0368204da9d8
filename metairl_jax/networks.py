"""Networks: Gaussian MLP actor-critic, GRU actor-critic (RL²-style), AIRL reward net.

All take *normalised* observations; normalisation statistics live beside the parameters
(``metairl_jax.policy.PolicyVars``) so they are saved and transferred with them.
"""

from __future__ import annotations

from collections.abc import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


def _dense(features: int, scale: float = 1.0) -> nn.Dense:
    # Scaled LeCun-normal weights, of the same variance as PPO's usual orthogonal(scale) init.
    # Not orthogonal itself: its QR decomposition, vmapped over 16+ runs on the CPU, was seen
    # to hang jaxlib's LAPACK call (0% CPU, never returning) in jax 0.10.2.
    return nn.Dense(
        features, kernel_init=nn.initializers.variance_scaling(scale**2, "fan_in", "normal")
    )


class MLP(nn.Module):
    """tanh MLP with a linear output layer."""

    hidden: Sequence[int]
    out: int
    out_scale: float = 1.0

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for h in self.hidden:
            x = nn.tanh(_dense(h, jnp.sqrt(2.0))(x))
        return _dense(self.out, self.out_scale)(x)


class ActorCritic(nn.Module):
    """Gaussian policy (state-independent learned log std) and a separate value tower.

    ``__call__(obs [..., obs]) -> (mean [..., act], log_std [act], value [...])``.
    """

    action_size: int
    hidden: Sequence[int] = (32, 32)
    init_log_std: float = 0.0

    @nn.compact
    def __call__(self, obs: jax.Array):
        mean = MLP(self.hidden, self.action_size, 0.01, name="pi")(obs)
        log_std = self.param(
            "log_std", nn.initializers.constant(self.init_log_std), (self.action_size,)
        )
        value = MLP(self.hidden, 1, 1.0, name="v")(obs)[..., 0]
        return mean, log_std, value


class GRUActorCritic(nn.Module):
    """The paper's Meta-RNN policy: embed (s_t, a_{t−1}, d_{t−1}) with an MLP (32, 16), a GRU
    cell (16), then a Gaussian head and a value head on the hidden state.

    ``__call__(h [..., H], obs, prev_action, prev_done) -> (h', mean, log_std, value)``.
    """

    action_size: int
    embed: Sequence[int] = (32, 16)
    hidden_size: int = 16
    init_log_std: float = 0.0

    @nn.compact
    def __call__(self, h, obs, prev_action, prev_done):
        x = jnp.concatenate([obs, prev_action, prev_done[..., None].astype(obs.dtype)], -1)
        for f in self.embed:
            x = nn.tanh(_dense(f, jnp.sqrt(2.0))(x))
        h, y = nn.GRUCell(self.hidden_size, name="gru")(h, x)
        mean = _dense(self.action_size, 0.01)(y)
        log_std = self.param(
            "log_std", nn.initializers.constant(self.init_log_std), (self.action_size,)
        )
        value = MLP((32,), 1, 1.0, name="v")(jnp.concatenate([y, x], -1))[..., 0]
        return h, mean, log_std, value


class RewardNet(nn.Module):
    """AIRL reward: base reward g(s, a, s') and potential h(s), 2×32 each.

    Which inputs g sees follows imitation's ``BasicRewardNet`` flags. Returns ``(g, h(s),
    h(s'))``; the shaping with γ and the terminal mask is in ``metairl_jax.airl``.
    """

    hidden: Sequence[int] = (32, 32)
    use_state: bool = True
    use_action: bool = True
    use_next_state: bool = False

    @nn.compact
    def __call__(self, obs, action, next_obs):
        parts = []
        if self.use_state:
            parts.append(obs)
        if self.use_action:
            parts.append(action)
        if self.use_next_state:
            parts.append(next_obs)
        if not parts:
            raise ValueError("RewardNet needs at least one of use_state/use_action/use_next_state")
        g = MLP(self.hidden, 1, name="g")(jnp.concatenate(parts, -1))[..., 0]
        potential = MLP(self.hidden, 1, name="h")
        both = potential(jnp.stack([obs, next_obs]))[..., 0]
        return g, both[0], both[1]


def gaussian_log_prob(mean: jax.Array, log_std: jax.Array, x: jax.Array) -> jax.Array:
    """log N(x; mean, exp(log_std)²), summed over the last axis."""
    z = (x - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def gaussian_entropy(log_std: jax.Array) -> jax.Array:
    return jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e), axis=-1)
