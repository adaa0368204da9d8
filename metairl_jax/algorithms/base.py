"""What the algorithms share: one Reptile meta-trainer and one k-shot adapter, driven by an
``AlgorithmSpec`` (one per file of this folder, each opening with its own pseudo-code).

An algorithm is *what it transfers*: its policy network, its ``PolicyTransfer`` (four hooks:
``init``, ``starts``, ``update``, ``test_start``) and whether φ is meta-learned. This file
branches on those properties only, never on an algorithm's name:

    meta-iteration (``make_meta_chunk``), B tasks i of the training set:
        θ_i ← transfer.starts(θ_meta)        φ_i ← φ_G
        (θ_i, φ_i) ← M AIRL iterations on task i          (vmapped over the B tasks)
        θ_meta ← transfer.update(θ_meta, θ_{1..B})
        φ_G ← φ_G + α (mean_i φ_i − φ_G)      if spec.transfer_reward
    adaptation (``make_adapter``), one test task, k demos:
        θ ← transfer.test_start(θ_meta)       φ ← φ_G (or fresh)
        AIRL for the interaction cap, φ frozen for spec.frozen_reward_fraction of it;
        the deterministic loss every eval_every iterations, the first before any (zero-shot)

B = 1 is the paper's Algorithm 1/2. r̂ from a separate AIRL run is ``context.py``'s.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from metairl_jax import inputs
from metairl_jax.airl import (
    AIRLState,
    RewardVars,
    airl_iterations,
    context_reward_fn,
    init_airl_state,
    init_reward,
    make_airl_policy,
    shaped_reward,
)
from metairl_jax.algorithms.budget import make_budget
from metairl_jax.algorithms.context import context_keys, make_context_airl
from metairl_jax.algorithms.spec import (
    AlgorithmSpec,
    airl_config_for,
    broadcast,
    resolve_spec,
    tree_take,
    uses_airl_context,
)
from metairl_jax.checks import ConfigError
from metairl_jax.evaluate import policy_loss
from metairl_jax.policy import PolicyVars
from metairl_jax.reptile import interpolate, meta_batch_mean, transfer_stats
from metairl_jax.types import Demos

if TYPE_CHECKING:  # annotations only: config.py imports the algorithm files
    from metairl_jax.algorithms.config import MetaConfig


@struct.dataclass
class MetaState:
    """Meta-learned variables of one seed.

    ``policy`` is the global policy θ_G, or for Meta-AIRL's task-specific variant the stacked
    per-training-task policies (leading axis n_tasks). ``context``: with
    ``MetaConfig.context.source="airl"`` the frozen single-task AIRL reward of every training
    task (leading axis n_tasks), read as r̂ on that task; else None.
    """

    reward: RewardVars
    policy: PolicyVars
    iteration: jax.Array
    context: RewardVars | None = None


def transfer_stats_count(spec: AlgorithmSpec, cfg: MetaConfig, env) -> float:
    """The count a transferred normaliser is capped at (``MetaConfig.transfer_stats_batches``
    batches of this algorithm's AIRL iterations)."""
    return float(cfg.transfer_stats_batches * make_budget(spec, cfg, env).per_iteration)


def init_meta_state(
    spec: AlgorithmSpec,
    cfg: MetaConfig,
    env,
    key,
    n_tasks: int,
    *,
    tasks=None,
    demos=None,
    context=None,
) -> MetaState:
    """The meta-learned variables before meta-training. With ``uses_airl_context``,
    ``MetaState.context`` is ``context`` (the rewards ``[n_tasks]`` of the separate AIRL runs
    on ``context_keys(key, n_tasks)``, fit elsewhere) or, without it, fit here on every
    training task (``tasks``, ``demos [n_tasks, K, T]``, all K demos; vmapped over tasks)."""
    spec = resolve_spec(spec, cfg)
    if spec.trainer is not None:
        return spec.trainer.init_meta_state(spec, cfg, env, key, n_tasks, tasks=tasks, demos=demos)
    acfg = airl_config_for(spec, cfg)
    policy = make_airl_policy(acfg, env)
    k_r, k_p = jax.random.split(key)
    pvars = spec.policy.init(policy, k_p, n_tasks)
    if not uses_airl_context(spec, cfg):
        context = None
    elif context is None:
        if tasks is None or demos is None:
            raise ValueError(
                f"{spec.name} with context.source=airl needs the training tasks and demos"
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
    if spec.trainer is not None:
        return spec.trainer.make_meta_chunk(spec, cfg, env, n_iterations)
    acfg = airl_config_for(spec, cfg)
    policy = make_airl_policy(acfg, env)
    B, M = cfg.meta_batch, cfg.inner_iterations
    prior = transfer_stats_count(spec, cfg, env)

    def meta_iteration(ms: MetaState, key, tasks, demos: Demos):
        n_tasks = demos.obs.shape[0]
        k_task, k_init, k_inner = jax.random.split(key, 3)
        ids = jax.random.choice(k_task, n_tasks, (B,), replace=B > n_tasks)
        pvars = spec.policy.starts(ms.policy, policy, ids, k_init, prior)
        context = None if ms.context is None else tree_take(ms.context, ids)
        states = jax.vmap(lambda p, r, c: init_airl_state(acfg, p, r, c, env.action_size))(
            pvars, broadcast(ms.reward, B), context
        )
        n_demos = demos.obs.shape[1]

        def inner(state, task, task_demos, k):
            return airl_iterations(acfg, policy, env, state, task, task_demos, n_demos, k, M)

        states, metrics = jax.vmap(inner)(
            states, tree_take(tasks, ids), tree_take(demos, ids), jax.random.split(k_inner, B)
        )
        pol = spec.policy.update(ms.policy, states.policy.policy, ids, cfg, prior)
        reward = ms.reward
        if spec.transfer_reward:
            step = cfg.reward_step if spec.reward_step is None else spec.reward_step
            reward = interpolate(ms.reward, meta_batch_mean(states.reward), step)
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


class Adapter(NamedTuple):
    """Test-time adaptation in pieces, so a host loop can report progress between blocks.

    ``init(meta_state, task, demos, n_demos, key, context=None) -> AIRLState`` builds the
    starting point (with ``context.source="airl"`` r̂ is ``context``, the reward of the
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


def eval_key(key, j):
    """The key of an adaptation run's evaluation ``j`` (0: zero-shot), from the run's key."""
    return jax.random.fold_in(jax.random.fold_in(key, 1), j)


def block_key(key, j):
    """The key of an adaptation run's block ``j`` of AIRL iterations, from the run's key."""
    return jax.random.fold_in(jax.random.fold_in(key, 2), j)


def _checked(init, env):
    """``init`` that first checks one test task, its demos ``[K, T]`` and k against ``env``
    (at trace time: under jit and vmap the shapes are the per-run ones)."""

    def checked(ms, task, demos: Demos, n_demos, key, *args, **kwargs):
        inputs.tasks("task", task, env, batched=False)
        (k_available,) = inputs.demos("demos", demos, env, leading=1)
        inputs.shots("n_demos", n_demos, k_available)
        return init(ms, task, demos, n_demos, key, *args, **kwargs)

    return checked


def make_adapter(spec: AlgorithmSpec, cfg: MetaConfig, env) -> Adapter:
    adapter = _make_adapter(spec, cfg, env)
    return adapter._replace(init=_checked(adapter.init, env))


def _make_adapter(spec: AlgorithmSpec, cfg: MetaConfig, env) -> Adapter:
    _check_config(spec, cfg)
    spec = resolve_spec(spec, cfg)
    budget = make_budget(spec, cfg, env)
    budget.check(spec.name)
    if spec.trainer is not None:
        return spec.trainer.make_adapter(spec, cfg, env, budget)
    acfg = airl_config_for(spec, cfg)
    policy = make_airl_policy(acfg, env)
    n_iter = budget.adapt_iterations
    frozen = int(round(spec.frozen_reward_fraction * n_iter))
    prior = transfer_stats_count(spec, cfg, env)
    if cfg.adapt_disc_anneal:
        acfg = dataclasses.replace(acfg, disc_anneal_iterations=n_iter - frozen)

    def evaluate(state: AIRLState, task, key, j):
        k = eval_key(key, j)
        return policy_loss(
            policy,
            state.policy.policy,
            env,
            task,
            k,
            n_episodes=cfg.eval_episodes,
            episodes_per_trial=acfg.episodes_per_trial,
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
        k = block_key(key, j)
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

    return Adapter(init, block, evaluate, budget.adapt_blocks, budget.per_block, budget.context_run)


def learned_reward(spec: AlgorithmSpec, cfg: MetaConfig, state):
    """``(obs, action, next_obs, terminated) -> (f, g)``: the reward of a test-time run's final
    ``state`` on the env's transitions (Table 1 reoptimises g; EPIC compares it)."""
    spec = resolve_spec(spec, cfg)
    if spec.trainer is not None:
        return spec.trainer.learned_reward(spec, cfg, state)
    acfg, rv = airl_config_for(spec, cfg), state.reward

    def reward(obs, action, next_obs, terminated):
        return shaped_reward(acfg, rv.params, rv.obs_stats, obs, action, next_obs, terminated)

    return reward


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

    Runs AIRL on the test task for ``make_budget(spec, cfg, env).adapt_iterations``
    iterations (the interaction cap), from the transferred reward/policy or fresh ones. ``results``:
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


def _check_config(spec: AlgorithmSpec, cfg) -> None:
    from metairl_jax.algorithms.config import MetaConfig  # config.py imports this module

    if not isinstance(spec, AlgorithmSpec):
        raise inputs.InputTypeError(
            f"spec: expected an AlgorithmSpec (mj.get_algorithm(name)), got {type(spec).__name__}"
        )
    if not isinstance(cfg, MetaConfig):
        raise inputs.InputTypeError(f"cfg: expected a MetaConfig, got {type(cfg).__name__}")
    try:
        cfg.check(recurrent=spec.contextual)
        cfg.check_options(spec)
    except ConfigError:
        raise
    except ValueError as e:  # the dataclasses' checks name the field: one ConfigError
        raise ConfigError(str(e)) from None


def check_meta_inputs(spec: AlgorithmSpec, cfg: MetaConfig, env, tasks, demos) -> None:
    """The config, the training tasks ``[n_tasks]`` and their demos ``[n_tasks, K, T]``,
    checked against ``env`` before anything compiles (``metairl_jax.inputs``)."""
    _check_config(spec, cfg)
    n = inputs.tasks("tasks", tasks, env, batched=True)
    n_demo_tasks, _ = inputs.demos("demos", demos, env, leading=2)
    inputs.same_count("tasks", n, "demos", n_demo_tasks)


def meta_train(spec: AlgorithmSpec, cfg: MetaConfig, env, tasks: Any, demos: Demos, key):
    """Whole meta-training of one seed in one call (tests, small runs); the CLI instead runs
    ``make_meta_chunk`` chunk by chunk to report progress and checkpoint."""
    k_init, k_run = jax.random.split(key)
    check_meta_inputs(spec, cfg, env, tasks, demos)
    ms = init_meta_state(spec, cfg, env, k_init, demos.obs.shape[0], tasks=tasks, demos=demos)
    if not spec.meta_trains:
        return ms, {}
    return make_meta_chunk(spec, cfg, env, cfg.meta_iterations)(ms, k_run, tasks, demos)
