"""What the four algorithms share: one Reptile meta-trainer and one k-shot adapter.

The algorithms differ only in *what is transferred* (``AlgorithmSpec``, one per file of this
folder; the policy's hooks are a ``PolicyTransfer``):

| algo             | policy | ``PolicyTransfer``           | reward  | test-time start           |
|------------------|--------|------------------------------|---------|---------------------------|
| airl             | MLP    | FreshPolicy                  | none    | fresh φ, fresh θ          |
| meta_airl        | MLP    | TaskSpecificPolicy (or Fresh)| Reptile | φ_G, fresh θ (¼ φ frozen) |
| policy_meta_airl | MLP    | GlobalPolicy (Reptile β)     | Reptile | φ_G, θ_G                  |
| meta_rnn         | GRU    | GlobalPolicy(continuous): β=1| Reptile | φ_G, θ                    |
| meta_rnn_reward  | GRU+r̂  | GlobalPolicy(continuous): β=1| Reptile | φ_G, θ                    |
| meta_attention   | attn.  | GlobalPolicy(continuous): β=1| Reptile | φ_G, θ                    |

The last two are the paper's future-work ideas (its "Utilizing Past Rewards" and "Meta IRL
with Attention"): the contextual policy also reads r̂_{t−1}, the current learned reward of
the previous transition (or, ``MetaConfig.context_source="airl"``, the reward of a separate
single-task AIRL run on the task's demos, frozen); or a causal attention over the trial
replaces the GRU.

A meta-iteration samples a meta-batch of B training tasks, runs M AIRL iterations on each as
one ``vmap`` (from the transferred starting points, fresh optimiser states), then takes the
Reptile step towards the meta-batch mean. B = 1 is the paper's Algorithm 1/2.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from metairl_jax.airl import (
    AIRLConfig,
    AIRLState,
    RewardVars,
    airl_iteration,
    airl_iterations,
    context_reward_fn,
    init_airl_state,
    init_reward,
    make_airl_policy,
)
from metairl_jax.checks import positive
from metairl_jax.evaluate import policy_loss
from metairl_jax.policy import RECURRENT_KINDS, PolicyVars
from metairl_jax.reptile import interpolate, meta_batch_mean, pool_stats, transfer_stats
from metairl_jax.types import Demos

CONTEXT_SOURCES = ("learned", "airl")


@dataclasses.dataclass(frozen=True)
class MetaConfig:
    """Meta-training and adaptation budgets (see experiments/presets.py for the presets)."""

    airl: AIRLConfig = AIRLConfig()
    meta_iterations: int = 100
    inner_iterations: int = 10
    meta_batch: int = 1
    reward_step: float = 0.5  # α
    policy_step: float = 0.5  # β
    adapt_timesteps: int = 100_000
    eval_every: int = 5  # adaptation iterations between two points of the learning curve
    eval_episodes: int = 8
    meta_airl_policy: str = "task_specific"  # or "random"
    # Meta-AIRL's test-time policy-only phase (reward frozen at the meta-reward), as a fraction
    # of the adaptation iterations. population-irl's finetune freezes half (pol_itr = irl_itr
    # = it // 4: pirl/config/config.py:253-254); on validation tasks half scored decidedly
    # below a quarter, so a quarter (docs/fidelity.md, item 16). 0 adapts both from the start.
    meta_airl_frozen_fraction: float = 0.25
    # Continuous (β = 1) policies: the meta-policy's observation normaliser pools every
    # training task's data (uncapped), instead of being ~the last task's after each
    # meta-iteration; the test-time start reads it (reptile.pool_stats).
    pooled_policy_stats: bool = True
    # Test time only: decay the discriminator's rate linearly to 0 over the adaptation
    # iterations in which the reward learns (after Meta-AIRL's frozen phase); meta-training
    # keeps airl.disc_anneal_iterations. Overrides that field for the adaptation.
    adapt_disc_anneal: bool = False
    # The contextual (GRU, attention) policies' batches are trials: rnn_trials trials of
    # episodes_per_trial episodes each, minibatched over whole trials for back-propagation
    # through time.
    episodes_per_trial: int = 2
    rnn_trials: int = 16
    rnn_minibatches: int = 1  # BPTT cost on the CPU is per minibatch: one scan per epoch
    # A transferred observation normaliser keeps its meta-learned mean/var as a prior worth
    # this many AIRL batches of samples (its count is capped, not interpolated), so the task's
    # own data outweighs it after a few iterations (metairl_jax/reptile.py:transfer_stats).
    transfer_stats_batches: float = 1.0
    # The reward-conditioned algorithms' r̂_{t−1}: "f" (shaped, what the generator optimises)
    # or "g" (the base reward); ``attention_reward`` gives it to Meta-Attention too.
    context_reward: str = "f"
    attention_reward: bool = False
    # Whose reward r̂ is: "learned" (the one being meta-learned and adapted) or "airl" (a
    # separate single-task AIRL run's on the task's demos, then frozen: one per training task
    # before meta-training, one on the k demos before each adaptation). Its budget is
    # ``context_airl_timesteps`` test-task steps (0: ``adapt_timesteps``, AIRL's own budget),
    # counted in the adaptation's env steps.
    context_source: str = "learned"
    context_airl_timesteps: int = 0

    def check(self, recurrent: bool = False, label: str = "meta") -> None:
        """``recurrent``: a GRU algorithm runs (its trials are minibatched whole)."""
        for name in (
            "meta_iterations",
            "inner_iterations",
            "meta_batch",
            "adapt_timesteps",
            "eval_every",
            "eval_episodes",
            "episodes_per_trial",
            "rnn_trials",
        ):
            positive(f"{label}.{name}", getattr(self, name))
        self.airl.check(f"{label}.airl")
        if recurrent and self.rnn_trials % self.rnn_minibatches:
            raise ValueError(
                f"{label}.rnn_trials={self.rnn_trials} is not divisible by {label}."
                f"rnn_minibatches={self.rnn_minibatches} (Meta-RNN minibatches whole trials)"
            )
        for name in ("reward_step", "policy_step"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise ValueError(f"{label}.{name}={v} must be in (0, 1]")
        if self.context_reward not in ("f", "g"):
            raise ValueError(f"{label}.context_reward={self.context_reward!r}: choose f or g")
        if self.context_source not in CONTEXT_SOURCES:
            raise ValueError(
                f"{label}.context_source={self.context_source!r}: choose learned or airl"
            )
        if self.context_airl_timesteps < 0:
            raise ValueError(
                f"{label}.context_airl_timesteps={self.context_airl_timesteps} must be >= 0 "
                "(0: adapt_timesteps)"
            )
        if self.meta_airl_policy not in ("task_specific", "random"):
            raise ValueError(f"{label}.meta_airl_policy must be task_specific or random")
        if not 0.0 <= self.meta_airl_frozen_fraction < 1.0:
            raise ValueError(
                f"{label}.meta_airl_frozen_fraction={self.meta_airl_frozen_fraction} must be "
                "in [0, 1)"
            )


@struct.dataclass
class MetaState:
    """Meta-learned variables of one seed.

    ``policy`` is the global policy θ_G, or for Meta-AIRL's task-specific variant the stacked
    per-training-task policies (leading axis n_tasks). ``context``: with
    ``MetaConfig.context_source="airl"`` the frozen single-task AIRL reward of every training
    task (leading axis n_tasks), read as r̂ on that task; else None.
    """

    reward: RewardVars
    policy: PolicyVars
    iteration: jax.Array
    context: RewardVars | None = None


def _tree_take(tree, idx):
    return jax.tree.map(lambda x: x[idx], tree)


def _broadcast(tree, n: int):
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *x.shape)), tree)


class PolicyTransfer:
    """How an algorithm's policy θ crosses tasks (the hooks each algorithm's file picks):
    ``init`` its meta-learned form, ``starts`` the B inner runs' starting policies in a
    meta-iteration, ``update`` the meta-policy from the B adapted ones, ``test_start`` the
    test-time start. The base class is "no meta-learned policy": fresh everywhere."""

    meta_trains = False  # whether meta-training changes the policy at all

    def init(self, policy, key, n_tasks: int):
        return policy.init(key)

    def starts(self, meta_policy, policy, ids, key, prior: float):
        return jax.vmap(policy.init)(jax.random.split(key, ids.shape[0]))

    def update(self, meta_policy, local, ids, cfg: MetaConfig, prior: float):
        return meta_policy

    def test_start(self, meta_policy, policy, key, prior: float):
        return policy.init(key)


@dataclasses.dataclass(frozen=True)
class FreshPolicy(PolicyTransfer):
    """A fresh θ for every task, in meta-training and at test time (AIRL; Meta-AIRL's
    ``random`` variant)."""


@dataclasses.dataclass(frozen=True)
class TaskSpecificPolicy(PolicyTransfer):
    """One θ per training task (a stacked pytree indexed by task id), continued whenever its
    task is drawn; a fresh θ at test time (Meta-AIRL, the paper's choice)."""

    meta_trains = True

    def init(self, policy, key, n_tasks: int):
        return jax.vmap(policy.init)(jax.random.split(key, n_tasks))

    def starts(self, meta_policy, policy, ids, key, prior: float):
        return _tree_take(meta_policy, ids)

    def update(self, meta_policy, local, ids, cfg: MetaConfig, prior: float):
        return jax.tree.map(lambda all_, new: all_.at[ids].set(new), meta_policy, local)


@dataclasses.dataclass(frozen=True)
class GlobalPolicy(PolicyTransfer):
    """One global θ_G moved by Reptile (step β = ``MetaConfig.policy_step``) towards the
    meta-batch mean: the start of every task and of test-time adaptation (PolicyMetaAIRL).
    ``continuous``: β := 1, θ trained continuously across tasks (Meta-RNN)."""

    continuous: bool = False
    meta_trains = True

    def starts(self, meta_policy, policy, ids, key, prior: float):
        # capped: a pooled normaliser holds all of meta-training's data (no-op otherwise)
        return _broadcast(transfer_stats(meta_policy, prior), ids.shape[0])

    def update(self, meta_policy, local, ids, cfg: MetaConfig, prior: float):
        if self.continuous and cfg.pooled_policy_stats:
            # θ carried on; the normaliser pools each inner run's own data into the meta one
            params = meta_batch_mean(local.params)
            start = transfer_stats(meta_policy.obs_stats, prior)
            return PolicyVars(params, pool_stats(meta_policy.obs_stats, start, local.obs_stats))
        beta = 1.0 if self.continuous else cfg.policy_step
        # the global policy is what the next task starts from: its normaliser count capped
        return transfer_stats(interpolate(meta_policy, meta_batch_mean(local), beta), prior)

    def test_start(self, meta_policy, policy, key, prior: float):
        return transfer_stats(meta_policy, prior)


@dataclasses.dataclass(frozen=True)
class AlgorithmSpec:
    """What one algorithm is: its policy network, how its policy and reward cross tasks, and
    (``configure``) the choices it takes from ``MetaConfig``."""

    name: str
    policy_kind: str = "mlp"
    policy: PolicyTransfer = FreshPolicy()
    transfer_reward: bool = True
    frozen_reward_fraction: float = 0.0  # test time: a policy-only phase first (Meta-AIRL)
    context_reward: bool = False  # its contextual policy reads r̂_{t−1} (MetaConfig's f or g)
    configure: Callable[[AlgorithmSpec, MetaConfig], AlgorithmSpec] | None = None

    @property
    def meta_trains(self) -> bool:
        return self.transfer_reward or self.policy.meta_trains


def resolve_spec(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    """The spec with the algorithm's config-dependent choices made (``spec.configure``)."""
    return spec if spec.configure is None else spec.configure(spec, cfg)


def airl_config_for(spec: AlgorithmSpec, cfg: MetaConfig) -> AIRLConfig:
    """Contextual policies run trials (``cfg.episodes_per_trial`` episodes each); the others
    episodes."""
    spec = resolve_spec(spec, cfg)
    a = dataclasses.replace(
        cfg.airl,
        policy_kind=spec.policy_kind,
        episodes_per_trial=1,
        context_reward=cfg.context_reward if spec.context_reward else "none",
    )
    if spec.policy_kind in RECURRENT_KINDS:
        ppo = dataclasses.replace(a.ppo, n_envs=cfg.rnn_trials, num_minibatches=cfg.rnn_minibatches)
        a = dataclasses.replace(a, ppo=ppo, episodes_per_trial=cfg.episodes_per_trial)
    return a


def uses_airl_context(spec: AlgorithmSpec, cfg: MetaConfig) -> bool:
    """Whether the algorithm's r̂ comes from a separate single-task AIRL run."""
    return resolve_spec(spec, cfg).context_reward and cfg.context_source == "airl"


# The separate AIRL run behind context_source="airl": the AIRL algorithm's (MLP, fresh φ, θ).
_SINGLE_TASK = AlgorithmSpec("context_airl")


def _context_airl_iterations(cfg: MetaConfig, env) -> tuple[int, int]:
    """(iterations, env steps per iteration) of one separate single-task AIRL run."""
    per_iter = airl_config_for(_SINGLE_TASK, cfg).steps_per_iteration(env)
    return max(1, (cfg.context_airl_timesteps or cfg.adapt_timesteps) // per_iter), per_iter


def context_airl_steps(spec: AlgorithmSpec, cfg: MetaConfig, env) -> int:
    """Env steps of one separate single-task AIRL run (0 unless ``uses_airl_context``)."""
    if not uses_airl_context(spec, cfg):
        return 0
    n, per_iter = _context_airl_iterations(cfg, env)
    return n * per_iter


class ContextFit(NamedTuple):
    """The separate single-task AIRL behind ``context_source="airl"``, from a fresh reward
    and MLP policy on the first ``n_demos`` demos (``context_airl_timesteps``); its reward is
    what such a policy reads as r̂.

    ``fit(task, demos [K, T], n_demos, key) -> RewardVars`` is the whole run as one scan;
    ``init(key) -> AIRLState`` and ``run(state, task, demos, n_demos, key, start, n)`` (``n``
    static) the same run in pieces, iterations ``[start, start + n)`` with the iteration keys
    of ``fit``, so a host loop can show progress and checkpoint between them.
    """

    init: Any
    run: Any
    fit: Any
    n_iterations: int
    steps_per_iteration: int


def context_keys(key, n: int):
    """The keys of the ``n`` separate AIRL runs of one meta-state init (or of one adaptation,
    ``n = None``: a single key) drawn from that init's (adaptation's) key."""
    k = jax.random.fold_in(key, 3)
    return k if n is None else jax.random.split(k, n)


def make_context_airl(cfg: MetaConfig, env) -> ContextFit:
    acfg = airl_config_for(_SINGLE_TASK, cfg)
    policy = make_airl_policy(acfg, env)
    n_total, per_iter = _context_airl_iterations(cfg, env)

    def init(key):
        k_p, k_r, _ = jax.random.split(key, 3)
        return init_airl_state(
            acfg, policy.init(k_p), init_reward(acfg, env, k_r), action_size=env.action_size
        )

    def run(state, task, demos: Demos, n_demos, key, start, n: int):
        keys = jax.random.split(jax.random.split(key, 3)[2], n_total)
        keys = jax.lax.dynamic_slice_in_dim(keys, start, n)

        def body(s, k):
            return airl_iteration(acfg, policy, env, s, task, demos, n_demos, k)

        return jax.lax.scan(body, state, keys)[0]

    def fit(task, demos: Demos, n_demos, key):
        return run(init(key), task, demos, n_demos, key, 0, n_total).reward

    return ContextFit(init, run, fit, n_total, per_iter)


def transfer_stats_count(spec: AlgorithmSpec, cfg: MetaConfig, env) -> float:
    """The count a transferred normaliser is capped at (``MetaConfig.transfer_stats_batches``
    batches of this algorithm's AIRL iterations)."""
    per_iter = airl_config_for(resolve_spec(spec, cfg), cfg).steps_per_iteration(env)
    return float(cfg.transfer_stats_batches * per_iter)


def init_meta_state(
    spec: AlgorithmSpec,
    cfg: MetaConfig,
    env,
    key,
    n_tasks: int,
    tasks=None,
    demos=None,
    context=None,
) -> MetaState:
    """The meta-learned variables before meta-training. With ``uses_airl_context``,
    ``MetaState.context`` is ``context`` (the rewards ``[n_tasks]`` of the separate AIRL runs
    on ``context_keys(key, n_tasks)``, fit elsewhere) or, without it, fit here on every
    training task (``tasks``, ``demos [n_tasks, K, T]``, all K demos; vmapped over tasks)."""
    spec = resolve_spec(spec, cfg)
    acfg = airl_config_for(spec, cfg)
    policy = make_airl_policy(acfg, env)
    k_r, k_p = jax.random.split(key)
    pvars = spec.policy.init(policy, k_p, n_tasks)
    if not uses_airl_context(spec, cfg):
        context = None
    elif context is None:
        if tasks is None or demos is None:
            raise ValueError(
                f"{spec.name} with context_source=airl needs the training tasks and demos"
            )
        fit = jax.vmap(make_context_airl(cfg, env).fit, in_axes=(0, 0, None, 0))
        context = fit(tasks, demos, demos.obs.shape[1], context_keys(key, n_tasks))
    return MetaState(init_reward(acfg, env, k_r), pvars, jnp.zeros((), jnp.int32), context)


def make_meta_chunk(spec: AlgorithmSpec, cfg: MetaConfig, env, n_iterations: int):
    """``chunk(meta_state, key, tasks, demos) -> (meta_state, metrics [n_iterations])``.

    ``tasks``/``demos`` are the training set (leading axis n_tasks). Jit it, vmap it over
    seeds (meta_state and key batched, the training set shared).
    """
    spec = resolve_spec(spec, cfg)
    acfg = airl_config_for(spec, cfg)
    policy = make_airl_policy(acfg, env)
    B, M = cfg.meta_batch, cfg.inner_iterations
    prior = transfer_stats_count(spec, cfg, env)

    def meta_iteration(ms: MetaState, key, tasks, demos: Demos):
        n_tasks = demos.obs.shape[0]
        k_task, k_init, k_inner = jax.random.split(key, 3)
        ids = jax.random.choice(k_task, n_tasks, (B,), replace=B > n_tasks)
        pvars = spec.policy.starts(ms.policy, policy, ids, k_init, prior)
        context = None if ms.context is None else _tree_take(ms.context, ids)
        states = jax.vmap(lambda p, r, c: init_airl_state(acfg, p, r, c, env.action_size))(
            pvars, _broadcast(ms.reward, B), context
        )
        n_demos = demos.obs.shape[1]

        def inner(state, task, task_demos, k):
            return airl_iterations(acfg, policy, env, state, task, task_demos, n_demos, k, M)

        states, metrics = jax.vmap(inner)(
            states, _tree_take(tasks, ids), _tree_take(demos, ids), jax.random.split(k_inner, B)
        )
        pol = spec.policy.update(ms.policy, states.policy.policy, ids, cfg, prior)
        reward = ms.reward
        if spec.transfer_reward:
            reward = interpolate(ms.reward, meta_batch_mean(states.reward), cfg.reward_step)
        # the global reward is what the next task starts from: its normaliser count capped
        reward = transfer_stats(reward, prior)
        # Metrics of the last inner iteration, averaged over the meta-batch.
        metrics = jax.tree.map(lambda m: m[:, -1].mean(), metrics)
        return MetaState(reward, pol, ms.iteration + 1, ms.context), metrics

    def chunk(ms: MetaState, key, tasks, demos):
        def body(m, k):
            return meta_iteration(m, k, tasks, demos)

        return jax.lax.scan(body, ms, jax.random.split(key, n_iterations))

    return chunk


def adapt_iterations(spec: AlgorithmSpec, cfg: MetaConfig, env) -> int:
    """Test-time AIRL iterations: the most whole ``eval_every`` blocks within the cap."""
    per_iter = airl_config_for(resolve_spec(spec, cfg), cfg).steps_per_iteration(env)
    return (cfg.adapt_timesteps // per_iter) // cfg.eval_every * cfg.eval_every


class Adapter(NamedTuple):
    """Test-time adaptation in pieces, so a host loop can report progress between blocks.

    ``init(meta_state, task, demos, n_demos, key, context=None) -> AIRLState`` builds the
    starting point (with ``context_source="airl"`` r̂ is ``context``, the reward of the
    separate single-task AIRL on the first ``n_demos`` demos with ``context_keys(key, None)``,
    or, without it, that AIRL runs here: ``steps_before`` test-task steps, counted in
    ``curve_steps``);
    ``block(state, task, demos, n_demos, key, j) -> (state, train_losses [eval_every])`` runs
    block ``j`` of ``eval_every`` AIRL iterations; ``evaluate(state, task, key, j) -> [E]`` the
    deterministic per-episode losses (j = 0 before any block: zero-shot). ``n_points`` blocks
    fill the interaction cap. Each is its own jitted program in the CLI's host loop (XLA CPU
    was seen to stall on the fused whole for batches of 16+ runs).
    """

    init: Any
    block: Any
    evaluate: Any
    n_points: int
    steps_per_block: int
    steps_before: int = 0


def make_adapter(spec: AlgorithmSpec, cfg: MetaConfig, env) -> Adapter:
    spec = resolve_spec(spec, cfg)
    acfg = airl_config_for(spec, cfg)
    policy = make_airl_policy(acfg, env)
    per_iter = acfg.steps_per_iteration(env)
    n_iter = adapt_iterations(spec, cfg, env)
    if n_iter <= 0:
        raise ValueError(
            f"adapt_timesteps={cfg.adapt_timesteps} is below one evaluation interval "
            f"({cfg.eval_every} iterations × {per_iter} steps)"
        )
    frozen = int(round(spec.frozen_reward_fraction * n_iter))
    prior = transfer_stats_count(spec, cfg, env)
    if cfg.adapt_disc_anneal:
        acfg = dataclasses.replace(acfg, disc_anneal_iterations=n_iter - frozen)

    def evaluate(state: AIRLState, task, key, j):
        k = jax.random.fold_in(jax.random.fold_in(key, 1), j)
        return policy_loss(
            policy,
            state.policy.policy,
            env,
            task,
            k,
            cfg.eval_episodes,
            acfg.episodes_per_trial,
            context_reward=context_reward_fn(acfg, state),
        )

    fit_context = make_context_airl(cfg, env).fit if uses_airl_context(spec, cfg) else None

    def init(ms: MetaState, task, demos: Demos, n_demos, key, context=None):
        k_p, k_r = jax.random.split(key)
        reward = (
            transfer_stats(ms.reward, prior)
            if spec.transfer_reward
            else init_reward(acfg, env, k_r)
        )
        pvars = spec.policy.test_start(ms.policy, policy, k_p, prior)
        if fit_context is None:
            context = None
        elif context is None:
            context = fit_context(task, demos, n_demos, context_keys(key, None))
        return init_airl_state(acfg, pvars, reward, context, env.action_size)

    def block(state: AIRLState, task, demos: Demos, n_demos, key, j):
        k = jax.random.fold_in(jax.random.fold_in(key, 2), j)
        state, m = airl_iterations(
            acfg,
            policy,
            env,
            state,
            task,
            demos,
            n_demos,
            k,
            cfg.eval_every,
            frozen,
            j * cfg.eval_every,
        )
        return state, m["loss"]

    n_points, per_block = n_iter // cfg.eval_every, per_iter * cfg.eval_every
    return Adapter(init, block, evaluate, n_points, per_block, context_airl_steps(spec, cfg, env))


def adapt_results(adapter: Adapter, loss0, eval_losses, train_losses) -> dict:
    """Assembles the per-run results from ``loss0 [..., E]``, ``eval_losses [..., n, E]`` and
    ``train_losses [..., n, eval_every]`` (numpy or jax)."""
    xp = jnp if isinstance(loss0, jax.Array) else np
    curve = xp.concatenate([loss0[..., -1:], eval_losses[..., -1]], axis=-1)
    return {
        "loss": eval_losses[..., -1, -1],
        "episode_losses": eval_losses[..., -1, :],
        "curve": curve,
        "curve_steps": xp.broadcast_to(
            adapter.steps_before + xp.arange(adapter.n_points + 1) * adapter.steps_per_block,
            curve.shape,
        ),
        "train_loss": train_losses.reshape(*train_losses.shape[:-2], -1),
    }


def make_adapt(spec: AlgorithmSpec, cfg: MetaConfig, env):
    """``adapt(meta_state, task, demos [K, T], n_demos, key) -> (AIRLState, results)``.

    Runs AIRL on the test task for ``adapt_iterations(spec, cfg, env)`` iterations (the
    interaction cap), from the transferred reward/policy or fresh ones. ``results``:
      * ``loss``: final deterministic ground-truth loss (the trial's last episode for GRUs),
      * ``episode_losses``: ``[episodes_per_trial]`` losses of the final evaluation,
      * ``curve``: ``[n_points + 1]`` deterministic loss every ``eval_every`` iterations, the
        first point before any adaptation (zero-shot),
      * ``curve_steps``: test-task env steps at each curve point,
      * ``train_loss``: ``[iterations]`` stochastic batch losses.
    The blocks are a Python loop (unrolled under jit): the CLI instead calls ``make_adapter``'s
    pieces from a host loop, which reports progress and keeps each compiled program small.
    """
    adapter = make_adapter(spec, cfg, env)

    def adapt(ms: MetaState, task, demos: Demos, n_demos, key):
        state = adapter.init(ms, task, demos, n_demos, key)
        loss0 = adapter.evaluate(state, task, key, 0)
        evals, trains = [], []
        for j in range(adapter.n_points):
            state, tr = adapter.block(state, task, demos, n_demos, key, j)
            evals.append(adapter.evaluate(state, task, key, j + 1))
            trains.append(tr)
        return state, adapt_results(adapter, loss0, jnp.stack(evals), jnp.stack(trains))

    return adapt


def meta_train(spec: AlgorithmSpec, cfg: MetaConfig, env, tasks: Any, demos: Demos, key):
    """Whole meta-training of one seed in one call (tests, small runs); the CLI instead runs
    ``make_meta_chunk`` chunk by chunk to report progress and checkpoint."""
    k_init, k_run = jax.random.split(key)
    ms = init_meta_state(spec, cfg, env, k_init, demos.obs.shape[0], tasks, demos)
    if not spec.meta_trains:
        return ms, {}
    return make_meta_chunk(spec, cfg, env, cfg.meta_iterations)(ms, k_run, tasks, demos)
