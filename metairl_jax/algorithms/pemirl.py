"""PEMIRL (Yu, Yu, Finn & Ermon 2019, "Meta-Inverse Reinforcement Learning with Probabilistic
Context Variables"): one reward r(s, m) and one policy π(a | s, m) for every task, conditioned
on a latent task variable m that an encoder q(m | τ) infers from demos.

    pretraining:  q and a throwaway π' fit by behaviour cloning of the demos with
                  m ~ q(m | τ_E), plus kl_weight · KL(q(m | τ_E) ‖ N(0, I)); π' discarded
    meta-iteration, B training tasks i, one demo τ_i of each drawn:
        m_i ~ q(m | τ_i)
        (r, π) ← M AIRL iterations on the mixture of the B tasks, each episode in task i
                 seeing s ⊕ m_i, the expert samples the tasks' demos ⊕ m_i
        q ← encoder steps on imitation_weight · BC + kl_weight · KL
                 + info_weight · (−log q(m_i | τ^π_i)),  τ^π_i: π's episodes given m_i
                 + disc_weight · the discriminator's loss, its rows' m drawn from q
    adaptation, one test task, k demos:
        m̂ ← the mean of q(m | all k demos)
        zero-shot: π(a | s, m̂), no gradient step
        fine-tuned: AIRL on (r, π) at s ⊕ m̂ for the interaction cap

Everything here is AIRL on an env whose observation carries m (``ContextEnv``), so the
discriminator, the TRPO generator and the normalisers are airl.py's. What follows the public
code (ermongroup/MetaIRL) and where it differs: docs/algorithms/pemirl.md.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax
from flax import struct

from metairl_jax.airl import (
    GENERATOR_REWARDS,
    AIRLConfig,
    AIRLState,
    airl_iterations,
    demo_log_probs,
    discriminator_loss,
    init_airl_state,
    init_reward,
    make_airl_policy,
    shaped_reward,
)
from metairl_jax.algorithms import base
from metairl_jax.algorithms.spec import AlgorithmSpec, Trainer
from metairl_jax.checks import choice, positive
from metairl_jax.evaluate import policy_loss
from metairl_jax.policy import PolicyVars
from metairl_jax.rollout import rollout
from metairl_jax.types import Demos, RunningStats

PRIORS = ("normal", "point")
INFO_TARGETS = ("episodes", "demo")
REWARD_INPUTS = ("state", "airl")
LOG_STD_RANGE = (-5.0, 2.0)  # the encoder's log std is clipped: a finite KL and sampling


@dataclasses.dataclass(frozen=True)
class PEMIRLOptions:
    """PEMIRL's choices (``--set meta.pemirl.FIELD=VALUE``); the values are the public code's
    (scripts/maze_wall_meta_irl.py and inverse_rl/models/pretrain.py of ermongroup/MetaIRL)."""

    latent_dim: int = 3  # latent_dim=3
    encoder_hidden: tuple[int, ...] = (128, 128)  # context_encoder hidden_sizes=(128, 128)
    info_weight: float = 0.1  # info_coeff=0.1
    imitation_weight: float = 0.01  # imitation_coeff=0.01
    kl_weight: float = 0.1  # Pretrain(kl_weight=0.1)
    pretrain_steps: int = 1000  # pre_epoch=1000 (epochs of its demo batches; Adam steps here)
    pretrain_batch: int = 16  # demos per pretraining step
    encoder_lr: float = 1e-3  # Pretrain's and fit's lr=1e-3
    encoder_updates: int = 20  # max_itrs=20 steps per fit
    tasks_per_iteration: int = 0  # B; 0: every training task (the public code draws 50 demos)
    info_episodes: int = 2  # π's episodes per task for the information term, counted as steps
    # the discriminator's cross-entropy also trains q, through the m each row is conditioned on
    # (the public code applies cent_loss's gradient to the context encoder at weight 1,
    # inverse_rl/models/info_airl_state_train.py:162), kept on validation tasks: it raises the
    # θ-fixed reading (docs/algorithms/pemirl.md); 0: q learns only from BC, KL and info
    disc_weight: float = 1.0
    # whose log q(m | ·) the information term raises: "episodes", π's episodes given m (the
    # PEMIRL paper's I(m; τ^π), section 4.2); "demo", the demo m was drawn from, as the public
    # code's gradient for q reads it (info_airl_state_train.py:141-143), which with the KL
    # term leaves 0.05 σ² and so drives q's spread to 0
    info_target: str = "episodes"
    # the reward's inputs: "state", r(s, m) as the public code's state_only=True
    # (scripts/maze_wall_meta_irl.py:66); "airl", meta.airl's (g(s, a) unless set otherwise), the
    # inputs the other IRL algorithms' rewards take. PointMass observes only the position, so
    # r(s, m) there cannot express its velocity cost (docs/algorithms/pemirl.md)
    reward_inputs: str = "state"
    # The generator's reward: "airl", meta.airl's (the quick preset's f − log π, as the public
    # code's entropy_weight=1.0, scripts/maze_wall_meta_irl.py:28); else f, f_log_pi or g with
    # entropy_bonus as the generator's entropy coefficient (PPO's and TRPO's). f with 0.01 was
    # chosen on validation tasks: with f − log π the meta-training drifts far past the zero
    # action (docs/algorithms/pemirl.md). The paper presets' TRPO generator takes a bonus of 0:
    # TRPO's fixed-KL steps turned 0.01 into an ever wider Gaussian ("At the paper preset")
    generator_reward: str = "f"
    entropy_bonus: float = 0.01
    # the generator's epochs a batch for PEMIRL alone (meta.airl.ppo.update_epochs, which TRPO's
    # value fit reads too); None: meta.airl's. The quick preset's 4, against the shared 10, was
    # chosen on validation tasks (docs/algorithms/pemirl.md, "The quick preset's PPO epochs")
    ppo_epochs: int | None = None
    # "normal": m ~ q(m | τ), KL to N(0, I); "point": m ≡ 0 for every task (PEMIRL reduces to
    # AIRL on s ⊕ 0, the reduction its test checks)
    prior: str = "normal"

    def check(self, label: str = "meta.pemirl") -> None:
        for name in ("latent_dim", "pretrain_batch", "encoder_updates", "info_episodes"):
            positive(f"{label}.{name}", getattr(self, name))
        for name in ("pretrain_steps", "tasks_per_iteration"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 0:
                raise ValueError(f"{label}.{name}={getattr(self, name)!r} must be an integer >= 0")
        for name in (
            "info_weight",
            "imitation_weight",
            "kl_weight",
            "encoder_lr",
            "disc_weight",
            "entropy_bonus",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{label}.{name}={getattr(self, name)} must be >= 0")
        e = self.ppo_epochs
        if e is not None and (not isinstance(e, int) or isinstance(e, bool) or e <= 0):
            raise ValueError(f"{label}.ppo_epochs must be None or a positive integer, got {e!r}")
        choice(f"{label}.prior", self.prior, PRIORS)
        choice(f"{label}.info_target", self.info_target, INFO_TARGETS)
        choice(f"{label}.reward_inputs", self.reward_inputs, REWARD_INPUTS)
        choice(f"{label}.generator_reward", self.generator_reward, ("airl", *GENERATOR_REWARDS))


class Encoder(nn.Module):
    """q(m | τ_1..k): an MLP over each step's (s, a, s′), averaged over every step of the k
    demos, then the mean and log std of a diagonal Gaussian over m."""

    hidden: tuple[int, ...]
    latent_dim: int

    @nn.compact
    def __call__(self, steps: jax.Array, weight: jax.Array):
        h = steps
        for width in self.hidden:
            h = nn.relu(nn.Dense(width)(h))
        pooled = jnp.sum(h * weight[..., None], axis=range(h.ndim - 1)) / jnp.sum(weight)
        mean = nn.Dense(self.latent_dim)(pooled)
        log_std = jnp.clip(nn.Dense(self.latent_dim)(pooled), *LOG_STD_RANGE)
        return mean, log_std


def _encoder(opts: PEMIRLOptions) -> Encoder:
    return Encoder(opts.encoder_hidden, opts.latent_dim)


def _steps(demos: Demos) -> jax.Array:
    return jnp.concatenate([demos.obs, demos.action, demos.next_obs], axis=-1)


@struct.dataclass
class EncoderVars:
    """The encoder's parameters and the statistics its inputs are normalised by (the
    training demos' steps, fixed at init: PointMass positions reach tens while its actions
    stay near 1)."""

    params: Any
    stats: RunningStats


def init_encoder(opts: PEMIRLOptions, env, key: jax.Array, demos: Demos | None = None):
    """A fresh encoder; ``demos`` (any leading axes, then ``[T]``) set its input statistics."""
    width = 2 * env.observation_size + env.action_size
    stats = RunningStats.create(width)
    if demos is not None:
        stats = stats.update(_steps(demos))
    return EncoderVars(_encoder(opts).init(key, jnp.zeros((1, width)), jnp.ones((1,))), stats)


def encode(opts: PEMIRLOptions, enc: EncoderVars, demos: Demos, n_demos):
    """(mean, log std) of q(m | the first ``n_demos`` of ``demos [K, T]``) (a traced count);
    the point prior's m is 0 with no spread."""
    weight = jnp.broadcast_to(
        (jnp.arange(demos.obs.shape[0]) < n_demos)[:, None], demos.obs.shape[:2]
    )
    steps = enc.stats.normalize(_steps(demos))
    mean, log_std = _encoder(opts).apply(enc.params, steps, weight.astype(jnp.float32))
    if opts.prior == "point":
        return jnp.zeros_like(mean), jnp.full_like(log_std, LOG_STD_RANGE[0])
    return mean, log_std


def _sample(opts: PEMIRLOptions, key, mean, log_std):
    """m ~ q (reparameterised); the point prior's m is its one point."""
    if opts.prior == "point":
        return mean
    return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)


def _log_q(m, mean, log_std):
    z = (m - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z**2 - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def _kl_to_normal(mean, log_std):
    return jnp.sum(0.5 * (jnp.exp(2 * log_std) + mean**2 - 1.0) - log_std, axis=-1)


class ContextTask(NamedTuple):
    """Tasks (leading axis B) and their latent variables ``m [B, latent_dim]``."""

    task: Any
    m: jax.Array


@dataclasses.dataclass(frozen=True)
class ContextEnv:
    """The mixture of a ``ContextTask``'s B tasks, its observation s ⊕ m: each episode draws
    one of them at reset (B = 1: one task). The env knows nothing of how m is learned."""

    env: Any
    latent_dim: int

    @property
    def name(self) -> str:
        return self.env.name

    @property
    def observation_size(self) -> int:
        return self.env.observation_size + self.latent_dim

    @property
    def action_size(self) -> int:
        return self.env.action_size

    @property
    def episode_length(self) -> int:
        return self.env.episode_length

    def _with_m(self, state, m, i):
        return state.replace(obs=jnp.concatenate([state.obs, m]), physics=(i, state.physics))

    def reset(self, key, ct: ContextTask):
        k_i, k_r = jax.random.split(key)
        i = jax.random.randint(k_i, (), 0, ct.m.shape[0])
        task = jax.tree.map(lambda x: x[i], ct.task)
        return self._with_m(self.env.reset(k_r, task), ct.m[i], i)

    def step(self, state, action, ct: ContextTask):
        i, physics = state.physics
        base = state.replace(obs=state.obs[: self.env.observation_size], physics=physics)
        task = jax.tree.map(lambda x: x[i], ct.task)
        return self._with_m(self.env.step(base, action, task), ct.m[i], i)

    def zero_action_loss(self, ct: ContextTask):
        """The zero action's loss on a one-task ``ContextTask`` (a test-time run's)."""
        return self.env.zero_action_loss(jax.tree.map(lambda x: x[0], ct.task))


def with_m(demos: Demos, m: jax.Array) -> Demos:
    """``demos [..., T]`` with ``m`` (broadcast over the demos and steps) after each obs."""
    tile = jnp.broadcast_to(m[..., None, None, :], (*demos.obs.shape[:-1], m.shape[-1]))
    return demos._replace(
        obs=jnp.concatenate([demos.obs, tile], -1),
        next_obs=jnp.concatenate([demos.next_obs, tile], -1),
    )


@struct.dataclass
class PEMIRLState:
    """One seed's meta-learned variables: the shared reward and policy (an ``AIRLState`` on
    the ``ContextEnv``) and the encoder."""

    airl: AIRLState
    encoder: Any
    encoder_opt: Any
    iteration: jax.Array


class AdaptState(NamedTuple):
    """A test-time run: the AIRL state at s ⊕ m̂ and m̂ itself."""

    airl: AIRLState
    m: jax.Array


def airl_config(acfg: AIRLConfig, opts: PEMIRLOptions) -> AIRLConfig:
    """PEMIRL's AIRL on an MLP policy: r(s, m) for ``reward_inputs="state"`` (the public
    code's ``state_only=True``), else the inputs of ``acfg`` (``meta.airl.use_action``,
    ``use_next_state``), which the other IRL algorithms use; the generator's reward and
    entropy bonus of ``opts`` unless ``generator_reward="airl"``; its ``ppo_epochs`` if set."""
    acfg = dataclasses.replace(acfg, policy_kind="mlp", context_reward="none")
    if opts.ppo_epochs is not None:
        acfg = dataclasses.replace(
            acfg, ppo=dataclasses.replace(acfg.ppo, update_epochs=opts.ppo_epochs)
        )
    if opts.generator_reward != "airl":
        acfg = dataclasses.replace(
            acfg,
            generator_reward=opts.generator_reward,
            ppo=dataclasses.replace(acfg.ppo, ent_coef=opts.entropy_bonus),
            trpo=dataclasses.replace(acfg.trpo, ent_coef=opts.entropy_bonus),
        )
    if opts.reward_inputs == "state":
        return dataclasses.replace(acfg, use_action=False, use_next_state=False)
    return acfg


def _bc_loss(policy, pvars, demos: Demos, m):
    """−mean log π(a_E | s_E ⊕ m) over one demo ``[T]``."""
    d = with_m(jax.tree.map(lambda x: x[None], demos), m)
    obs, act = d.obs[0], d.action[0]
    prev_a = jnp.zeros_like(act)
    prev_d = jnp.zeros(obs.shape[:1])
    log_prob, _, _ = policy.evaluate(pvars.params, pvars.obs_stats, obs, act, prev_a, prev_d)
    return -jnp.mean(log_prob)


def _encoder_opt(opts: PEMIRLOptions):
    return optax.adam(opts.encoder_lr)


def _demo_obs_stats(opts: PEMIRLOptions, demos: Demos) -> RunningStats:
    """A normaliser of s ⊕ m: the demos' statistics for s, the prior's (0, 1) for m."""
    s = RunningStats.create(demos.obs.shape[-1]).update(demos.obs)
    z, one = jnp.zeros((opts.latent_dim,)), jnp.ones((opts.latent_dim,))
    return s.replace(mean=jnp.concatenate([s.mean, z]), var=jnp.concatenate([s.var, one]))


def _pretrain(opts, policy, enc: EncoderVars, tasks_demos: Demos, key) -> EncoderVars:
    """The public code's ``Pretrain``: q and a throwaway policy by BC + KL on random demos."""
    if opts.pretrain_steps == 0 or opts.prior == "point":
        return enc
    n_tasks, n_demos = tasks_demos.obs.shape[:2]
    k_pol, k_run = jax.random.split(key)
    throwaway = PolicyVars(policy.init(k_pol).params, _demo_obs_stats(opts, tasks_demos))
    params = (enc.params, throwaway.params)
    opt = _encoder_opt(opts)

    def loss(p, i, j, k):
        one = jax.tree.map(lambda x: x[i, j], tasks_demos)
        q = EncoderVars(p[0], enc.stats)
        mean, log_std = encode(opts, q, jax.tree.map(lambda x: x[None], one), 1)
        m = _sample(opts, k, mean, log_std)
        bc = _bc_loss(policy, throwaway.replace(params=p[1]), one, m)
        return bc + opts.kl_weight * _kl_to_normal(mean, log_std)

    def step(carry, k):
        p, s = carry
        ki, kj, km = jax.random.split(k, 3)
        b = opts.pretrain_batch
        i = jax.random.randint(ki, (b,), 0, n_tasks)
        j = jax.random.randint(kj, (b,), 0, n_demos)

        def batch(p):
            return jnp.mean(jax.vmap(loss, (None, 0, 0, 0))(p, i, j, jax.random.split(km, b)))

        g = jax.grad(batch)(p)
        upd, s = opt.update(g, s, p)
        return (optax.apply_updates(p, upd), s), None

    (params, _), _ = jax.lax.scan(
        step, (params, opt.init(params)), jax.random.split(k_run, opts.pretrain_steps)
    )
    return enc.replace(params=params[0])


def init_pemirl(opts: PEMIRLOptions, acfg: AIRLConfig, env, key, tasks_demos: Demos) -> PEMIRLState:
    """The meta-state before meta-training: a fresh reward and policy on s ⊕ m, and the
    encoder after its pretraining on the training tasks' demos ``[n_tasks, K, T]``."""
    acfg = airl_config(acfg, opts)
    cenv = ContextEnv(env, opts.latent_dim)
    policy = make_airl_policy(acfg, cenv)
    k_e, k_pre, k_p, k_r = jax.random.split(key, 4)
    enc = _pretrain(opts, policy, init_encoder(opts, env, k_e, tasks_demos), tasks_demos, k_pre)
    airl = init_airl_state(
        acfg, policy.init(k_p), init_reward(acfg, cenv, k_r), None, env.action_size
    )
    return PEMIRLState(airl, enc, _encoder_opt(opts).init(enc.params), jnp.zeros((), jnp.int32))


def _rows(d: Demos, log_pi: jax.Array) -> dict:
    """``[B, E, T]`` transitions as the discriminator's flat rows."""
    flat = lambda x: x.reshape(-1, *x.shape[3:])  # noqa: E731
    return {
        "obs": flat(d.obs),
        "action": flat(d.action),
        "next_obs": flat(d.next_obs),
        "terminated": flat(d.terminated),
        "log_pi": flat(log_pi),
    }


def _disc_through_m(opts, acfg, policy, airl: AIRLState, q, episodes, ep_log_pi, one, demos, key):
    """The discriminator's cross-entropy as a function of the encoder ``q``, the reward fixed.

    Policy rows (π's episodes ``[B, E, T]``) see m ~ q(m | the demo π was given), expert rows
    (one random demo per task) m ~ q(m | that demo itself), as the public code builds its batch
    (inverse_rl/models/info_airl_state_train.py:207-235). log π stays the sampled one."""
    B, K = demos.obs.shape[:2]
    k_p, k_e, k_pick = jax.random.split(key, 3)
    mu, ls = jax.vmap(lambda d: encode(opts, q, d, 1))(one)
    m_p = _sample(opts, k_p, mu, ls)
    pick = jax.random.randint(k_pick, (B,), 0, K)
    ex = jax.tree.map(lambda x: x[jnp.arange(B), pick][:, None], demos)  # [B, 1, T]
    e_mu, e_ls = jax.vmap(lambda d: encode(opts, q, d, 1))(ex)
    m_e = _sample(opts, k_e, e_mu, e_ls)
    pvars = airl.policy.policy
    ex_log_pi = jax.vmap(lambda d: demo_log_probs(policy, pvars, d))(
        with_m(ex, jax.lax.stop_gradient(m_e))
    )
    rv = airl.reward
    loss, _ = discriminator_loss(
        rv.params,
        rv.obs_stats,
        acfg,
        _rows(with_m(episodes, m_p), ep_log_pi),
        _rows(with_m(ex, m_e), ex_log_pi),
    )
    return loss


class EncoderBatch(NamedTuple):
    """What a meta-iteration's encoder steps read: one demo of each task ``one [B, 1, T]`` and
    the m drawn from it ``[B, latent_dim]``, π's episodes given m ``[B, E, T]`` (base obs) with
    their log π ``[B, E, T]``, and the tasks' demos ``[B, K, T]``."""

    one: Demos
    m: jax.Array
    episodes: Demos
    ep_log_pi: jax.Array
    demos: Demos


def encoder_loss(opts, acfg, policy, airl: AIRLState, enc: EncoderVars, params, b, key):
    """``(loss, mean information term)`` of the encoder ``params``: imitation_weight · BC of π
    given m ~ q(m | τ), kl_weight · KL(q ‖ N(0, I)), info_weight · the information term
    (``info_target``) and disc_weight · the discriminator's loss through m."""
    k_s, k_d = jax.random.split(key)
    q = enc.replace(params=params)
    pvars = airl.policy.policy
    mu, ls = jax.vmap(lambda d: encode(opts, q, d, 1))(b.one)
    m_bc = _sample(opts, k_s, mu, ls)
    bc = jax.vmap(lambda d, mi: _bc_loss(policy, pvars, jax.tree.map(lambda x: x[0], d), mi))(
        b.one, m_bc
    )
    if opts.info_target == "demo":
        info = -_log_q(m_bc, mu, ls)
    else:
        q_mu, q_ls = jax.vmap(lambda d: encode(opts, q, d, d.obs.shape[0]))(b.episodes)
        info = -_log_q(b.m, q_mu, q_ls)
    total = opts.imitation_weight * bc + opts.kl_weight * _kl_to_normal(mu, ls)
    loss = jnp.mean(total + opts.info_weight * info)
    if opts.disc_weight:
        loss += opts.disc_weight * _disc_through_m(
            opts, acfg, policy, airl, q, b.episodes, b.ep_log_pi, b.one, b.demos, k_d
        )
    return loss, jnp.mean(info)


def make_meta_chunk(opts: PEMIRLOptions, acfg: AIRLConfig, env, inner_iterations: int, n: int):
    """``chunk(state, key, tasks, demos) -> (state, metrics [n])``: ``n`` meta-iterations on the
    training set (``tasks``, ``demos [n_tasks, K, T]``); jit it, vmap it over seeds."""
    acfg = airl_config(acfg, opts)
    cenv = ContextEnv(env, opts.latent_dim)
    policy = make_airl_policy(acfg, cenv)
    opt = _encoder_opt(opts)

    def meta_iteration(st: PEMIRLState, key, tasks, demos: Demos):
        n_tasks, K = demos.obs.shape[:2]
        B = opts.tasks_per_iteration or n_tasks
        k_ids, k_demo, k_m, k_airl, k_info, k_enc = jax.random.split(key, 6)
        ids = jax.random.permutation(k_ids, n_tasks)[:B]
        task_demos = jax.tree.map(lambda x: x[ids], demos)
        picks = jax.random.randint(k_demo, (B,), 0, K)
        one = jax.tree.map(lambda x: x[jnp.arange(B), picks][:, None], task_demos)  # [B, 1, T]
        mean, log_std = jax.vmap(lambda d: encode(opts, st.encoder, d, 1))(one)
        m = jax.lax.stop_gradient(_sample(opts, k_m, mean, log_std))
        ct = ContextTask(jax.tree.map(lambda x: x[ids], tasks), m)
        pool = jax.tree.map(lambda x: x.reshape(B * K, *x.shape[2:]), with_m(task_demos, m))
        airl, metrics = airl_iterations(
            acfg, policy, cenv, st.airl, ct, pool, B * K, k_airl, inner_iterations
        )
        pvars = airl.policy.policy

        def own(task, mi, k):  # π's episodes given m_i, on task i alone
            single = ContextTask(jax.tree.map(lambda x: x[None], task), mi[None])
            return rollout(policy, pvars, cenv, single, k, opts.info_episodes)

        traj = jax.vmap(own)(ct.task, m, jax.random.split(k_info, B))  # [B, T, E, ...]
        ep_log_pi = jnp.swapaxes(traj.log_prob, 1, 2)
        base = env.observation_size
        episodes = Demos(
            jnp.swapaxes(traj.obs[..., :base], 1, 2),
            jnp.swapaxes(traj.action, 1, 2),
            jnp.swapaxes(traj.next_obs[..., :base], 1, 2),
            jnp.swapaxes(traj.terminated, 1, 2),
        )

        batch = EncoderBatch(one, m, episodes, ep_log_pi, task_demos)

        def enc_loss(params, k):
            return encoder_loss(opts, acfg, policy, airl, st.encoder, params, batch, k)

        def enc_step(carry, k):
            p, s = carry
            (_, info), g = jax.value_and_grad(enc_loss, has_aux=True)(p, k)
            upd, s = opt.update(g, s, p)
            return (optax.apply_updates(p, upd), s), info

        (enc, enc_opt), info = jax.lax.scan(
            enc_step,
            (st.encoder.params, st.encoder_opt),
            jax.random.split(k_enc, opts.encoder_updates),
        )
        last = jax.tree.map(lambda x: x[-1], metrics)
        out = PEMIRLState(airl, st.encoder.replace(params=enc), enc_opt, st.iteration + 1)
        return out, {**last, "info_loss": info[-1]}

    def chunk(st: PEMIRLState, key, tasks, demos):
        return jax.lax.scan(
            lambda s, k: meta_iteration(s, k, tasks, demos), st, jax.random.split(key, n)
        )

    return chunk


class AdaptFns(NamedTuple):
    """Test-time PEMIRL's three functions (``algorithms.Adapter``'s meanings)."""

    init: Any
    block: Any
    evaluate: Any


def make_adapter(
    opts: PEMIRLOptions, acfg: AIRLConfig, env, *, eval_every: int, eval_episodes: int
):
    """``init(state, task, demos [K, T], n_demos, key) -> AdaptState`` (m̂ from the first
    ``n_demos`` demos together), ``block(s, task, demos, n_demos, key, j)`` ``eval_every`` AIRL
    iterations at s ⊕ m̂, ``evaluate(s, task, key, j)`` the deterministic per-episode losses
    (j = 0: zero-shot, π(a | s, m̂) before any gradient step)."""
    acfg = airl_config(acfg, opts)
    cenv = ContextEnv(env, opts.latent_dim)
    policy = make_airl_policy(acfg, cenv)

    def single(task, m):
        return ContextTask(jax.tree.map(lambda x: x[None], task), m[None])

    def init(st: PEMIRLState, task, demos: Demos, n_demos, key):
        m, _ = encode(opts, st.encoder, demos, n_demos)
        a = st.airl
        return AdaptState(
            init_airl_state(acfg, a.policy.policy, a.reward, None, env.action_size), m
        )

    def block(s: AdaptState, task, demos: Demos, n_demos, key, j):
        k = base.block_key(key, j)
        airl, m = airl_iterations(
            acfg,
            policy,
            cenv,
            s.airl,
            single(task, s.m),
            with_m(demos, s.m),
            n_demos,
            k,
            eval_every,
            0,
            j * eval_every,
        )
        return AdaptState(airl, s.m), m["loss"]

    def evaluate(s: AdaptState, task, key, j):
        k = base.eval_key(key, j)
        return policy_loss(
            policy, s.airl.policy.policy, cenv, single(task, s.m), k, n_episodes=eval_episodes
        )

    return AdaptFns(init, block, evaluate)


def learned_reward(opts: PEMIRLOptions, acfg: AIRLConfig, state: AdaptState):
    """``(obs, action, next_obs, terminated) -> (f, g)`` of r(·, m̂) on the env's own
    transitions (m̂ appended, as the reward saw it)."""
    acfg, rv = airl_config(acfg, opts), state.airl.reward

    def reward(obs, action, next_obs, terminated):
        m = jnp.broadcast_to(state.m, (*obs.shape[:-1], state.m.shape[-1]))
        o, o2 = jnp.concatenate([obs, m], -1), jnp.concatenate([next_obs, m], -1)
        return shaped_reward(acfg, rv.params, rv.obs_stats, o, action, o2, terminated)

    return reward


@dataclasses.dataclass(frozen=True)
class PEMIRLTrainer(Trainer):
    """PEMIRL in the shared protocol's calls (``MetaConfig.pemirl`` its options)."""

    def init_meta_state(self, spec, cfg, env, key, n_tasks, *, tasks=None, demos=None):
        if demos is None:
            raise ValueError("pemirl's meta-state needs the training demos (its encoder's)")
        return init_pemirl(cfg.pemirl, cfg.airl, env, key, demos)

    def make_meta_chunk(self, spec, cfg, env, n_iterations: int):
        return make_meta_chunk(cfg.pemirl, cfg.airl, env, cfg.inner_iterations, n_iterations)

    def make_adapter(self, spec, cfg, env, budget):
        ad = make_adapter(
            cfg.pemirl, cfg.airl, env, eval_every=cfg.eval_every, eval_episodes=cfg.eval_episodes
        )
        return base.Adapter(ad.init, ad.block, ad.evaluate, budget.adapt_blocks, budget.per_block)

    def meta_steps(self, spec, cfg, env, n_train_tasks: int) -> int:
        opts = cfg.pemirl
        B = opts.tasks_per_iteration or n_train_tasks
        if n_train_tasks:
            B = min(B, n_train_tasks)
        per_iter = airl_config(cfg.airl, opts).steps_per_iteration(env)
        info = B * opts.info_episodes * env.episode_length
        return cfg.meta_iterations * (cfg.inner_iterations * per_iter + info)

    def learned_reward(self, spec, cfg, state):
        return learned_reward(cfg.pemirl, cfg.airl, state)


SPEC = AlgorithmSpec(
    "pemirl", trainer=PEMIRLTrainer(), infers_task=True, label="PEMIRL", rng_index=6
)

__all__ = [
    "SPEC",
    "AdaptState",
    "ContextEnv",
    "ContextTask",
    "Encoder",
    "EncoderBatch",
    "EncoderVars",
    "PEMIRLOptions",
    "PEMIRLState",
    "PEMIRLTrainer",
    "airl_config",
    "encode",
    "encoder_loss",
    "init_encoder",
    "init_pemirl",
    "learned_reward",
    "make_adapter",
    "make_meta_chunk",
    "with_m",
]
