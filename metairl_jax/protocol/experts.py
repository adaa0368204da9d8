"""Experts: PPO on the true reward per seed × task in one vmapped program, the best of
``restarts`` runs kept, and their demonstrations (every seed its own draw)."""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax.demos import collect_demos, task_dict
from metairl_jax.evaluate import normalized_score
from metairl_jax.expert import expert_policy, make_expert
from metairl_jax.parallel import sharded
from metairl_jax.types import Demos

from .config import ExperimentConfig
from .data import data_key, demo_keys, flat_runs, split_data
from .stage import Stage


def _expert_stage_progress(progress, steps_per_it: int):
    """The Stage's progress as ``progress(iterations, env steps/s, {"loss"})``; restored
    iterations as ``progress(done, None, {"loss"})``."""
    if progress is None:
        return None
    last = [0]

    def report(done, info, dt):
        n, last[0] = done - last[0], done
        if dt is None:
            progress(done, None, {"loss": float(info["curve"][:, -1].mean())})
        else:
            progress(n, n * steps_per_it / dt, {"loss": info})

    return report


def train_experts(
    cfg: ExperimentConfig, env, tasks, keys, *, progress=None, mesh=None, ckpt_dir=None
):
    """PPO experts for ``keys [S]`` × ``tasks [n]`` in chunks of one jitted, vmapped call
    (the seed × task runs flattened into one axis, sharded over the devices of ``mesh``).

    With ``ckpt_dir`` the states and curves are checkpointed after every chunk, and training
    continues from the latest checkpoint there: an interrupted run's resume gives the same
    experts as an uninterrupted run (each chunk's keys depend on the chunk index only).

    Returns ``(states [S, n], final losses [S, n], curve [S, n, iterations])``.
    """
    init, chunk, final_loss = make_expert(cfg.expert, env)
    n_tasks = jax.tree.leaves(tasks)[0].shape[0]
    S = keys.shape[0]
    run_keys, run_tasks = flat_runs(keys, tasks, n_tasks)
    states = jax.jit(jax.vmap(init))(jax.vmap(lambda k: jax.random.fold_in(k, 0))(run_keys))
    n_chunk = max(1, math.ceil(cfg.expert.iterations / 10))
    run_chunk = sharded(
        jax.vmap(lambda s, t, k, n: chunk(s, t, k, n), in_axes=(0, 0, 0, None)),
        3,
        mesh,
        static_argnums=(3,),
    )
    n_runs = jax.tree.leaves(states)[0].shape[0]
    steps_per_it = cfg.expert.steps_per_iteration(env) * S * n_tasks

    def step(carry, done, n):
        ks = jax.vmap(jax.random.fold_in, in_axes=(0, None))(run_keys, 1000 + done // n_chunk)
        new, m = run_chunk(carry["states"], run_tasks, ks, n)
        curve = np.concatenate([carry["curve"], np.asarray(m["loss"], np.float32)], axis=-1)
        return {"states": new, "curve": curve}, float(m["loss"][..., -1].mean())

    def like(done):
        return {"states": states, "curve": np.zeros((n_runs, done), np.float32)}

    stage = Stage("expert training", cfg.expert.iterations, n_chunk, ckpt_dir)
    carry = stage.run(like(0), step, like, _expert_stage_progress(progress, steps_per_it))
    states, curve = carry["states"], carry["curve"]
    k_eval = jax.vmap(lambda k: jax.random.fold_in(k, 2))(run_keys)
    final = sharded(jax.vmap(final_loss), 3, mesh)(states, run_tasks, k_eval)
    unflat = lambda x: x.reshape(S, n_tasks, *x.shape[1:])  # noqa: E731
    return (
        jax.tree.map(unflat, states),
        np.asarray(unflat(final)),
        unflat(curve),
    )


def train_best_experts(
    cfg: ExperimentConfig, env, tasks, keys, *, progress=None, mesh=None, ckpt_dir=None
):
    """``train_experts`` with ``cfg.expert.restarts`` PPO runs per seed × task (keys split per
    seed, all in one vmapped program), keeping per seed and task the run with the lowest final
    ground-truth loss. One restart trains with ``keys`` as given.

    Returns ``(states [S, n], final [S, n], curve [S, n, iterations], restart_losses [S, R, n])``.
    """
    R, S = cfg.expert.restarts, keys.shape[0]
    run_keys = (
        keys
        if R == 1
        else jax.vmap(lambda k: jax.random.split(k, R))(keys).reshape(S * R, *keys.shape[1:])
    )
    states, final, curves = train_experts(
        cfg, env, tasks, run_keys, progress=progress, mesh=mesh, ckpt_dir=ckpt_dir
    )
    per_seed = lambda x: x.reshape(S, R, *x.shape[1:])  # noqa: E731
    final = per_seed(np.asarray(final))
    best = np.argmin(final, axis=1)  # [S, n]
    s_idx, t_idx = np.arange(S)[:, None], np.arange(final.shape[2])[None, :]
    pick = lambda x: per_seed(x)[s_idx, best, t_idx]  # noqa: E731
    return jax.tree.map(pick, states), final[s_idx, best, t_idx], pick(np.asarray(curves)), final


def expert_demos(
    cfg: ExperimentConfig, env, policy_vars, tasks, n_demos: int, key, *, mesh=None
) -> Demos:
    """Demos of one expert per task (``policy_vars`` leaves ``[n, ...]``): leaves
    ``[n, K, T, ...]``. Sampled from the stochastic expert unless ``cfg.demo_policy`` is
    ``"deterministic"`` (the mean action: on a deterministic env every demo of a task is then
    nearly the same, and k demos carry little more than one)."""
    n_tasks = jax.tree.leaves(tasks)[0].shape[0]
    return _demo_fn(cfg, env, n_demos, mesh)(policy_vars, tasks, jax.random.split(key, n_tasks))


def _demo_fn(cfg: ExperimentConfig, env, n_demos: int, mesh=None):
    """``(policy_vars, tasks, keys) -> demos``, vmapped over its leading axis and sharded."""
    policy = expert_policy(cfg.expert, env)
    det = cfg.demo_policy == "deterministic"
    return sharded(
        jax.vmap(lambda pv, t, k: collect_demos(policy, pv, env, t, k, n_demos, deterministic=det)),
        3,
        mesh,
    )


def seed_expert_demos(cfg: ExperimentConfig, env, policy_vars, tasks, n_demos: int, mesh=None):
    """Every learning seed's own demos of every task, ``[S, n_tasks, K, T, ...]``: one vmapped
    call over seeds × tasks, each seed's task keys those ``expert_demos`` splits from its key."""
    S, n_tasks = cfg.seeds, jax.tree.leaves(tasks)[0].shape[0]
    rep = lambda x: jnp.concatenate([x] * S, 0)  # noqa: E731
    keys = jax.vmap(lambda k: jax.random.split(k, n_tasks))(demo_keys(cfg)).reshape(-1, 2)
    flat = _demo_fn(cfg, env, n_demos, mesh)(
        jax.tree.map(rep, policy_vars), jax.tree.map(rep, tasks), keys
    )
    return jax.tree.map(lambda x: x.reshape(S, n_tasks, *x.shape[1:]), flat)


def demo_meta(cfg: ExperimentConfig, env, tasks, expert_loss, zero, ref) -> dict:
    """The metadata saved beside a run's demos (``metairl_jax.demos.save_demos``)."""
    return {
        "env": env.name,
        "seed": cfg.data_seed,
        "n_train": cfg.n_train_tasks,
        "demo_policy": cfg.demo_policy,
        "tasks": task_dict(tasks),
        "expert_loss": np.asarray(expert_loss).tolist(),
        "optimal_loss": np.asarray(ref).tolist() if hasattr(env, "optimal_loss") else None,
        "reference_loss": np.asarray(ref).tolist(),
        "zero_action_loss": np.asarray(zero).tolist(),
    }


@functools.lru_cache(maxsize=32)
def _over_tasks(env, method: str):
    """``env.method`` vmapped and jitted: one program per env and method (each batch shape
    compiles once)."""
    return jax.jit(jax.vmap(getattr(env, method)))


def _per_task(env, method: str, tasks) -> np.ndarray:
    """``env.method`` of each task, compiled (an MJX episode op by op would take minutes)."""
    try:
        batched = _over_tasks(env, method)
    except TypeError:  # an unhashable user env: compiled on each call
        batched = jax.jit(jax.vmap(getattr(env, method)))
    return np.asarray(batched(tasks))


def reference_losses(env, tasks, expert_loss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each task's zero-action loss and reference loss (the optimum where the env has one,
    else the experts'). The env's methods are of one task (envs/base.py), so they are vmapped."""
    zero = _per_task(env, "zero_action_loss", tasks)
    if hasattr(env, "optimal_loss"):  # analytic: op by op, as the recorded runs computed it
        ref = np.asarray(jax.vmap(env.optimal_loss)(tasks))
    else:
        ref = expert_loss
    return zero, ref


# An expert whose loss is above this fraction of the zero action's leaves the normalised
# score (zero − L) / (zero − expert) a division by almost nothing: the log warns.
NEAR_ZERO_ACTION = 0.95


def expert_quality(env, expert_loss, zero, ref) -> str:
    """One log phrase on how good the experts are. With an analytic optimum (PointMass) that
    is the normalised score; without one the experts are the reference (score 1 by
    definition), so the phrase gives their loss as a fraction of the zero-action loss."""
    if hasattr(env, "optimal_loss"):
        return f"normalised score min {normalized_score(expert_loss, zero, ref).min():.3f}"
    frac = np.asarray(expert_loss) / np.asarray(zero)
    phrase = f"loss / zero-action loss median {np.median(frac):.3f}, max {frac.max():.3f}"
    near = int((frac > NEAR_ZERO_ACTION).sum())
    if near:  # the score's denominator, zero − expert loss, is then almost nothing
        phrase += (
            f"; on {near} of {frac.size} tasks the experts are within "
            f"{1 - NEAR_ZERO_ACTION:.0%} of the zero action, so normalised scores there are "
            "not meaningful (train the experts longer)"
        )
    return phrase


@dataclasses.dataclass
class DemoDraw:
    """The experts' demonstrations of every task: ``shared`` ``[n_tasks, K, T]`` (seed 0's,
    what a run folder's demos.npz holds) and, when every seed draws its own
    (``cfg.seed_demos`` and several seeds), ``per_seed`` ``[S, n_tasks, K, T]``."""

    shared: Demos
    per_seed: Demos | None
    meta: dict  # tasks, expert / reference / zero-action losses (``demo_meta``)


def draw_demos(cfg: ExperimentConfig, env, tasks, policy_vars, expert_loss, mesh=None):
    """The experts' (``policy_vars`` leaves ``[n_tasks, ...]``) demos and the ``Data`` the
    protocol runs on: ``(data, DemoDraw)``."""
    shared = expert_demos(
        cfg, env, policy_vars, tasks, cfg.demos_per_task, data_key(cfg, 2), mesh=mesh
    )
    zero, ref = reference_losses(env, tasks, expert_loss)
    meta = demo_meta(cfg, env, tasks, expert_loss, zero, ref)
    per_seed = None
    if cfg.seed_demos and cfg.seeds > 1:
        per_seed = seed_expert_demos(cfg, env, policy_vars, tasks, cfg.demos_per_task, mesh)
    draw = DemoDraw(shared, per_seed, meta)
    if per_seed is None:
        return split_data(cfg, tasks, shared, meta), draw
    return split_data(cfg, tasks, per_seed, meta, seed_axis=True), draw
