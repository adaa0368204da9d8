"""TRPO (Schulman et al. 2015): the paper's optimiser of the IRL generator (its Appendix 8.1).

One update on a ``[T, N]`` batch:
  1. GAE advantages on the given reward (``metairl_jax.ppo.gae``, as the PPO generator),
     standardised over the batch (rllab's ``center_adv=True``);
  2. the natural-gradient direction x ≈ H⁻¹g by ``cg_iters`` conjugate-gradient iterations on
     Fisher-vector products (H = Hessian of the mean KL at the old policy, forward-over-reverse
     ``jvp(grad)``, plus ``cg_damping``·I), g the gradient of the surrogate
     L(θ) = −mean(π_θ(a|s)/π_old(a|s)·Â) − ent_coef·mean entropy;
  3. a backtracking line search over θ_old − ratioⁱ·√(2δ / xᵀHx)·x, i = 0…max_backtracks−1,
     keeping the first step that lowers L *and* has mean KL(π_old‖π_θ) ≤ δ; if none does, the
     policy stays as it was (garage's ``accept_violation=False``);
  4. the value head fitted to the GAE targets by ``ppo.update_epochs`` epochs of Adam
     minibatches (the value loss of PPO, unclipped).

Defaults from rllab, which Gleave & Habryka's Meta-AIRL and inverse_rl's AIRL ran on:
mean-KL step size δ = 0.01 (``rllab/algos/npo.py``, ``step_size``), 10 CG iterations,
damping 1e-5, backtrack ratio 0.8 and 15 backtracks
(``rllab/optimizers/conjugate_gradient_optimizer.py``: ``cg_iters``, ``reg_coeff``,
``backtrack_ratio``, ``max_backtracks``); CG stops early below a squared residual of 1e-10
(``rllab/misc/krylov.py``). rllab's TRPO has no entropy term in the surrogate (ent_coef 0);
rllab fitted a separate baseline, here the policy's own value head is fitted instead.

Every step is a fixed-size array program (CG a ``fori_loop``, the line search all candidates
at once), so the update vmaps over tasks × seeds like the PPO one; recurrent (GRU) policies
are differentiated through time over whole trials.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import optax
from jax.flatten_util import ravel_pytree

from metairl_jax.checks import choice
from metairl_jax.policy import PolicyVars
from metairl_jax.ppo import PPOConfig, PPOState, _minibatches, advantages
from metairl_jax.types import Transition


@dataclasses.dataclass(frozen=True)
class TRPOConfig:
    """The trust-region part; discount, GAE λ, reward scale and the value fit come from the
    ``PPOConfig`` beside it (see the module docstring for where each default comes from)."""

    max_kl: float = 0.01
    cg_iters: int = 10
    cg_damping: float = 1e-5
    backtrack_ratio: float = 0.8
    max_backtracks: int = 15
    ent_coef: float = 0.0
    # Fisher-vector products: "gauss_newton" = Jᵀ M J v of the policy's output Jacobian J and
    # the Gaussian's Fisher M (one linearised forward + one transposed pass per product);
    # "hessian" = jvp(grad(mean KL)) (rllab's, re-running the network twice per product).
    # Equal at θ_old, where KL's gradient in the outputs vanishes (tests/algorithms/test_trpo.py).
    fvp: str = "gauss_newton"

    def check(self, label: str) -> None:
        if not self.max_kl > 0:
            raise ValueError(f"{label}.trpo.max_kl={self.max_kl} must be positive")
        choice(f"{label}.trpo.fvp", self.fvp, FVP_KINDS)


FVP_KINDS = ("gauss_newton", "hessian")
_CG_RESIDUAL_TOL = 1e-10


def split_value_params(params):
    """``(policy part, value head)`` of a flax actor-critic's params: the value head is the
    ``v`` sub-tree (its own tower for MLPs, the head on the shared trunk for the GRU)."""
    inner = dict(params["params"])
    value = inner.pop("v")
    return {"params": inner}, value


def merge_value_params(policy_part, value):
    return {"params": {**policy_part["params"], "v": value}}


def value_optimizer(cfg: PPOConfig) -> optax.GradientTransformation:
    return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(cfg.lr, eps=1e-5))


def init_trpo_state(cfg: PPOConfig, pvars: PolicyVars) -> PPOState:
    """``PPOState`` whose optimiser state is the value head's (the policy needs none)."""
    return PPOState(pvars, value_optimizer(cfg).init(split_value_params(pvars.params)[1]))


def conjugate_gradient(fvp, b: jax.Array, iters: int) -> jax.Array:
    """x ≈ A⁻¹b for a symmetric positive-definite A given as ``fvp(v) = A v`` (rllab's
    ``krylov.cg``, with its early stop as a mask so the loop has a fixed length)."""

    def body(_, c):
        x, r, p, rdotr = c
        active = rdotr > _CG_RESIDUAL_TOL
        z = fvp(p)
        alpha = rdotr / jnp.maximum(p @ z, 1e-30)
        x_new, r_new = x + alpha * p, r - alpha * z
        new_rdotr = r_new @ r_new
        p_new = r_new + new_rdotr / jnp.maximum(rdotr, 1e-30) * p
        keep = lambda new, old: jnp.where(active, new, old)  # noqa: E731
        return keep(x_new, x), keep(r_new, r), keep(p_new, p), keep(new_rdotr, rdotr)

    x0 = jnp.zeros_like(b)
    x, *_ = jax.lax.fori_loop(0, iters, body, (x0, b, b, b @ b))
    return x


def hessian_fvp(kl_fn, x0: jax.Array):
    """v ↦ ∇²KL(x0)·v by forward-over-reverse differentiation of ``kl_fn``."""
    grad_kl = jax.grad(kl_fn)
    return lambda v: jax.jvp(grad_kl, (x0,), (v,))[1]


def gauss_newton_fvp(dist_fn, x0: jax.Array):
    """``(fvp, (mean0, log_std0))``: v ↦ Jᵀ M J v for ``dist_fn: x → (mean [..., A], log_std
    [A] or [..., A])``, M the Fisher of the mean KL of diagonal Gaussians over the n samples:
    1/(n σ²) on the mean, 2/n per sample on the log std (summed over the samples sharing it).
    The forward pass is linearised once, outside the CG loop; its outputs at ``x0`` come back
    for the caller's old policy."""
    (mean0, log_std0), jvp_fn = jax.linearize(dist_fn, x0)
    vjp_fn = jax.linear_transpose(jvp_fn, x0)
    n = mean0.size // mean0.shape[-1]
    m_mean = jnp.exp(-2.0 * log_std0) / n
    m_log_std = 2.0 * mean0.shape[-1] / log_std0.size  # 2 for a shared [A], 2/n per sample

    def fvp(v):
        d_mean, d_log_std = jvp_fn(v)
        return vjp_fn((m_mean * d_mean, m_log_std * d_log_std))[0]

    return fvp, (mean0, log_std0)


def trust_region_step(
    loss_fn, kl_fn, x0: jax.Array, tcfg: TRPOConfig, fvp_fn=None, loss_and_kl_fn=None
):
    """One TRPO step on flat parameters: natural-gradient direction, then backtracking.

    Args:
      loss_fn: flat params → surrogate loss (to be lowered).
      kl_fn: flat params → mean KL(π_old ‖ π_params); 0 with zero gradient at ``x0``.
      fvp_fn: v ↦ the KL's Hessian at ``x0`` times v (default: ``hessian_fvp(kl_fn, x0)``).
      loss_and_kl_fn: both from one forward pass, for the line search's candidates (default:
        ``loss_fn`` and ``kl_fn`` apart).
    Returns:
      ``(new params, info)``; ``info``: ``accepted`` (bool), ``kl`` and ``loss`` of the
      kept parameters, ``backtracks`` (the index of the accepted ratio; max_backtracks if
      none), ``loss_before``.
    """
    loss0, g = jax.value_and_grad(loss_fn)(x0)
    hvp = fvp_fn or hessian_fvp(kl_fn, x0)

    def fvp(v):
        return hvp(v) + tcfg.cg_damping * v

    direction = conjugate_gradient(fvp, g, tcfg.cg_iters)
    shs = direction @ fvp(direction)
    full_step = jnp.sqrt(2.0 * tcfg.max_kl / (shs + 1e-8)) * direction
    ratios = tcfg.backtrack_ratio ** jnp.arange(tcfg.max_backtracks, dtype=x0.dtype)
    candidates = x0[None] - ratios[:, None] * full_step[None]
    both = loss_and_kl_fn or (lambda x: (loss_fn(x), kl_fn(x)))
    losses, kls = jax.vmap(both)(candidates)
    ok = (losses < loss0) & (kls <= tcfg.max_kl) & jnp.isfinite(losses) & jnp.isfinite(kls)
    accepted = ok.any()
    first = jnp.argmax(ok)
    x_new = jnp.where(accepted, candidates[first], x0)
    info = {
        "accepted": accepted,
        "kl": jnp.where(accepted, kls[first], 0.0),
        "loss": jnp.where(accepted, losses[first], loss0),
        "loss_before": loss0,
        "backtracks": jnp.where(accepted, first, tcfg.max_backtracks),
    }
    return x_new, info


def gaussian_kl(mean0, log_std0, mean1, log_std1) -> jax.Array:
    """KL(N(mean0, σ0²) ‖ N(mean1, σ1²)) of diagonal Gaussians, summed over the last axis."""
    var0, var1 = jnp.exp(2 * log_std0), jnp.exp(2 * log_std1)
    return jnp.sum(log_std1 - log_std0 + (var0 + (mean0 - mean1) ** 2) / (2 * var1) - 0.5, axis=-1)


def _fit_value(cfg: PPOConfig, policy, obs_stats, pol_part, value_part, opt_state, *, fit):
    """``update_epochs`` epochs of minibatch Adam on the value head under the policy part
    ``pol_part`` on ``fit = (traj, target, key)``: ``(value_part, opt_state, losses [epochs,
    minibatches])``."""
    traj, target, key = fit
    data = {
        "obs": traj.obs,
        "prev_action": traj.prev_action,
        "prev_done": traj.prev_done,
        "prev_reward": traj.prev_reward,
        "target": target,
    }
    opt = value_optimizer(cfg)

    def v_loss(vp, mb):
        params = merge_value_params(pol_part, vp)
        _, _, value = policy.distribution(
            params, obs_stats, mb["obs"], mb["prev_action"], mb["prev_done"], mb["prev_reward"]
        )
        return 0.5 * ((value - mb["target"]) ** 2).mean()

    def mb_step(c, mb):
        vp, o = c
        loss, grads = jax.value_and_grad(v_loss)(vp, mb)
        updates, o = opt.update(grads, o, vp)
        return (optax.apply_updates(vp, updates), o), loss

    def epoch(c, k):
        return jax.lax.scan(mb_step, c, _minibatches(policy, k, data, cfg.num_minibatches))

    (value_part, opt_state), v_losses = jax.lax.scan(
        epoch, (value_part, opt_state), jax.random.split(key, cfg.update_epochs)
    )
    return value_part, opt_state, v_losses


def trpo_update(
    cfg: PPOConfig,
    tcfg: TRPOConfig,
    policy,
    state: PPOState,
    traj: Transition,
    rewards: jax.Array,
    key: jax.Array,
) -> tuple[PPOState, dict]:
    """One TRPO policy step and value fit on one batch; then folds its observations into the
    policy's normaliser (as ``ppo_update``).

    Args:
      traj: the batch, ``[T, N]``, collected by ``state.policy``.
      rewards: the reward to optimise, ``[T, N]``.
    Returns:
      ``(state, metrics)``; metrics ``kl``, ``accepted``, ``backtracks``, ``surrogate_gain``,
      ``v_loss``, ``entropy``.
    """
    adv, target = advantages(cfg, policy, traj, rewards)
    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
    obs_stats = state.policy.obs_stats
    pol_part, value_part = split_value_params(state.policy.params)
    x0, unravel = ravel_pytree(pol_part)
    inputs = (traj.obs, traj.prev_action, traj.prev_done, traj.prev_reward)

    def dist(x):
        params = merge_value_params(unravel(x), value_part)
        mean, log_std, _ = policy.distribution(params, obs_stats, *inputs)
        return mean, log_std

    if tcfg.fvp == "gauss_newton":
        fvp_fn, old_dist = gauss_newton_fvp(dist, x0)
    elif tcfg.fvp == "hessian":
        fvp_fn, old_dist = None, dist(x0)
    else:
        raise ValueError(f"unknown TRPOConfig.fvp {tcfg.fvp!r}; valid: {', '.join(FVP_KINDS)}")
    mean_old, log_std_old = jax.lax.stop_gradient(old_dist)
    log_prob_old = traj.log_prob

    def surrogate_of(mean, log_std):
        z = (traj.action - mean) * jnp.exp(-log_std)
        log_prob = jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)
        entropy = jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e))
        return -(jnp.exp(log_prob - log_prob_old) * adv).mean() - tcfg.ent_coef * entropy

    def kl_of(mean, log_std):
        return gaussian_kl(mean_old, log_std_old, mean, log_std).mean()

    def surrogate_and_kl(x):  # one forward pass per line-search candidate
        d = dist(x)
        return surrogate_of(*d), kl_of(*d)

    x_new, info = trust_region_step(
        lambda x: surrogate_of(*dist(x)),
        lambda x: kl_of(*dist(x)),
        x0,
        tcfg,
        fvp_fn,
        surrogate_and_kl,
    )
    new_pol_part = unravel(x_new)

    # Value fit on the new trunk (the GRU's value head reads the shared hidden state).
    fit = (traj, target, key)
    value_part, opt_state, v_losses = _fit_value(
        cfg, policy, obs_stats, new_pol_part, value_part, state.opt_state, fit=fit
    )
    params = merge_value_params(new_pol_part, value_part)
    new_policy = PolicyVars(params, obs_stats.update(traj.obs))
    metrics = {
        "kl": info["kl"],
        "accepted": info["accepted"].astype(jnp.float32),
        "backtracks": info["backtracks"].astype(jnp.float32),
        "surrogate_gain": info["loss_before"] - info["loss"],
        "v_loss": v_losses[-1].mean(),
        "entropy": jnp.sum(log_std_old + 0.5 * jnp.log(2 * jnp.pi * jnp.e)),
    }
    return PPOState(new_policy, opt_state), metrics
