"""Test time: the seeds × tasks × k adaptation grid, Table 1's reoptimisation (with its
ground-truth row) and EPIC, each one vmapped program over the flattened runs."""

from __future__ import annotations

import functools
import time

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax import algorithms, epic
from metairl_jax.algorithms import AlgorithmSpec
from metairl_jax.expert import make_expert_steps
from metairl_jax.parallel import halving_on_oom, make_mesh, map_runs, run_group, sharded

from . import stage as stages
from .config import ExperimentConfig
from .data import Data, data_key, grid_index, grid_keys, take, unflat_grid
from .meta import fit_contexts


def adapt_keys(cfg: ExperimentConfig, spec: AlgorithmSpec) -> jax.Array:
    """The key of every flattened adaptation run (seed-major, then test task, then k)."""
    return grid_keys(cfg, 13, spec.rng_index, len(cfg.shots))


def adapt_group(cfg: ExperimentConfig, adapter, args, mesh=None) -> int | None:
    """Runs per vmapped group of the adaptation's blocks on each device: ``cfg.adapt_group``,
    or with 0 as many as 40 % of the device's memory holds by XLA's estimate for one run (None:
    all at once). Paper-preset Meta-Attention needs this on a 24 GiB CPU (docs/design.md)."""
    mesh = mesh or make_mesh()
    n_runs = jax.tree.leaves(args[0])[0].shape[0]
    per_device = -(-n_runs // mesh.size)
    if cfg.adapt_group > 0:
        return cfg.adapt_group if cfg.adapt_group < per_device else None
    if per_device <= 1:  # one run a device: nothing to group, no estimate to compile
        return None
    one = [jax.tree.map(lambda x: x[0], a) for a in args[:5]] + list(args[5:])
    return run_group(adapter.block, one, n_runs, mesh)[0]


def _adapt_report(progress, n_points: int):
    """The Stage's report as ``progress(block, n_blocks, steps/s, mean loss)`` (``steps/s``
    None for a restored block count)."""

    def report(done, info, dt):
        if progress is None:
            return
        if dt is None:  # restored
            progress(done, n_points, None, float(np.mean(info["evals"][:, -1, -1])))
        else:
            progress(done, n_points, *info)

    return report


def _grid_args(spec, cfg, data, meta_states):
    """The flattened runs' (meta-states, tasks, demos, shots, keys), seed-major."""
    s_i, p_i, k_i = grid_index(cfg, len(cfg.shots))
    return (
        take(meta_states, s_i),
        take(data.test_tasks, p_i),
        data.run_test_demos(s_i, p_i),
        jnp.asarray(cfg.shots)[k_i],
        adapt_keys(cfg, spec),
    )


def _adapt_starts(spec, cfg, env, adapter, args, *, mesh, context):
    """Every flattened run's starting state (``args``: ``_grid_args``); with
    ``context.source="airl"`` the k demos' own single-task AIRL runs first (``context``: their
    progress and checkpoint folder)."""
    _, run_tasks, run_demos, run_shots, keys = args
    if not algorithms.uses_airl_context(spec, cfg.meta):
        return sharded(jax.vmap(adapter.init), 5, mesh)(*args)
    context = fit_contexts(
        cfg,
        env,
        jax.vmap(lambda k: algorithms.context_keys(k, None))(keys),
        run_tasks,
        run_demos,
        run_shots,
        name=f"{spec.name} single-task AIRL on the k demos",
        mesh=mesh,
        progress=context[0],
        ckpt_dir=context[1],
    )
    return sharded(jax.vmap(adapter.init), 6, mesh)(*args, context)


def _grouped_fns(spec, cfg, adapter, args, mesh, log):
    """The adaptation's ``(block, evaluate)``, sharded over ``mesh`` and vmapped in groups of
    ``adapt_group(...)`` runs (``log`` says so), halved where a group runs out of device memory
    (``parallel.halving_on_oom``)."""
    per_device = -(-args[4].shape[0] // mesh.size)
    group = adapt_group(cfg, adapter, args, mesh)
    if group is not None and log is not None:
        log(
            f"{spec.name} adaptation: {per_device} runs per device, "
            f"vmapped in groups of {group} to fit the device's memory"
        )
    grouped = halving_on_oom(
        lambda g: (
            sharded(map_runs(adapter.block, 5, g), 5, mesh),
            sharded(map_runs(adapter.evaluate, 3, g), 3, mesh),
        ),
        group,
        per_device,
        log,
    )
    return functools.partial(grouped, 0), functools.partial(grouped, 1)


def adapt_all(
    spec: AlgorithmSpec,
    cfg: ExperimentConfig,
    env,
    data: Data,
    meta_states,
    *,
    mesh=None,
    progress=None,
    ckpt_dir=None,
    context_progress=None,
    context_ckpt_dir=None,
    log=None,
):
    """k-shot adaptation of every seed × test task × k, the runs flattened into one vmapped
    axis sharded over ``mesh``; a host loop over evaluation blocks (one jitted call each)
    reports ``progress(block, n_blocks, steps/s, mean loss)``. A device's runs are vmapped
    in groups of ``adapt_group(...)`` runs when all at once would not fit its memory (``log``
    says so). With ``context.source="airl"``
    each run's separate single-task AIRL comes first (``fit_contexts``, with
    ``context_progress`` and ``context_ckpt_dir``).

    With ``ckpt_dir`` the states and curves so far are checkpointed between blocks (see
    ``SAVE_EVERY_S``), and adaptation continues from the latest checkpoint there: the
    resumed runs end as an uninterrupted adaptation would (each block's keys depend on the
    block index only). A restored block count is reported as ``progress(block, n_blocks,
    None, mean loss)``.

    Returns ``(airl_states, results)`` with leading axes ``[S, P, n_shots]``.
    """
    adapter = algorithms.make_adapter(spec, cfg.meta, env)
    mesh = mesh or make_mesh()
    args = _grid_args(spec, cfg, data, meta_states)
    _, run_tasks, run_demos, run_shots, keys = args
    context = (context_progress, context_ckpt_dir)
    states = _adapt_starts(spec, cfg, env, adapter, args, mesh=mesh, context=context)
    n_runs = keys.shape[0]
    args = (states, run_tasks, run_demos, run_shots, keys, jnp.asarray(0))
    block, evaluate = _grouped_fns(spec, cfg, adapter, args, mesh, log)
    loss0 = evaluate(states, run_tasks, keys, jnp.asarray(0))
    tr = jax.eval_shape(map_runs(adapter.block, 5), *args)[1]

    def like(done):  # evaluations and training losses so far, [runs, blocks, ...]
        return {
            "states": states,
            "evals": np.zeros((n_runs, done, *loss0.shape[1:]), loss0.dtype),
            "trains": np.zeros((n_runs, done, *tr.shape[1:]), tr.dtype),
        }

    def step(carry, j, n):
        t0 = time.perf_counter()
        new, tr = block(carry["states"], run_tasks, run_demos, run_shots, keys, jnp.asarray(j))
        ev = evaluate(new, run_tasks, keys, jnp.asarray(j + 1))
        grow = lambda a, x: np.concatenate([a, np.asarray(x)[:, None]], 1)  # noqa: E731
        out = {"states": new, "evals": grow(carry["evals"], ev)}
        out["trains"] = grow(carry["trains"], tr)
        sps = n_runs * adapter.steps_per_block / (time.perf_counter() - t0)
        return out, (sps, float(np.mean(ev[:, -1])))

    stage = stages.Stage(
        f"{spec.name} adaptation", adapter.n_points, 1, ckpt_dir, stages.SAVE_EVERY_S
    )
    carry = stage.run(like(0), step, like, _adapt_report(progress, adapter.n_points))
    states, evals, trains = carry["states"], carry["evals"], carry["trains"]
    res = algorithms.adapt_results(adapter, loss0, evals, trains)
    return unflat_grid(cfg, len(cfg.shots), states), unflat_grid(cfg, len(cfg.shots), res)


REOPT_BLOCKS = 10  # Table 1's PPO checkpoints about this often: MuJoCo's runs ~7 min on a card


def _reopt_block(iterations: int) -> int:
    """Iterations a block: the largest divisor of ``iterations`` up to a ``REOPT_BLOCKS``th
    of them, so that every block is one compiled program (a shorter last one would compile a
    second, minutes on MuJoCo)."""
    top = max(1, iterations // REOPT_BLOCKS)
    return max(d for d in range(1, top + 1) if iterations % d == 0)


def _fresh_ppo(cfg, env, name, keys, tasks, reward_fn=None, rvars=None, *, mesh, ckpt, progress):
    """One fresh PPO with the reoptimisation budget (``cfg.reopt``) per run (``keys``,
    ``tasks``, and with ``reward_fn`` each run's ``rvars``), in blocks of iterations
    (``progress(done, iterations, restored)`` after each, and once for a restored count).
    With ``ckpt`` the PPO states are checkpointed between blocks (see ``SAVE_EVERY_S``) and a
    rerun continues from the latest one, ending as an uninterrupted run does: every block is
    one program, and each iteration keeps its key wherever the run was cut. Returns each run's
    final ground-truth loss."""
    init, steps, final_loss = make_expert_steps(cfg.reopt, env, reward_fn)
    n_it = cfg.reopt.iterations
    keys = jax.vmap(lambda k: jax.random.split(k, 3))(keys)
    # [runs, n_it] on the host: a block's slice of a device array would compile a slice op
    # for every block's offset
    it_keys = np.asarray(jax.vmap(lambda k: jax.random.split(k, n_it))(keys[:, 1]))
    shared = () if rvars is None else (rvars,)
    run = sharded(jax.vmap(lambda s, t, ks, *rv: steps(s, t, ks, *rv)[0]), 3 + len(shared), mesh)

    def step(states, done, n):
        return run(states, tasks, it_keys[:, done : done + n], *shared), None

    def report(done, _info, dt):
        if progress is not None:
            progress(done, n_it, dt is None)

    stage = stages.Stage(name, n_it, _reopt_block(n_it), ckpt, stages.SAVE_EVERY_S)
    states = stage.run(sharded(jax.vmap(init), 1, mesh)(keys[:, 0]), step, progress=report)
    return sharded(jax.vmap(final_loss), 3, mesh)(states, tasks, keys[:, 2])


def reoptimize_ground_truth(
    cfg: ExperimentConfig, env, data: Data, mesh=None, *, ckpt_dir=None, progress=None
) -> np.ndarray:
    """Table 1's ground-truth row: a fresh PPO with the reoptimisation budget (``cfg.reopt``)
    on the true reward, per seed × adaptation task, so the learned rewards are compared with
    the true one under the same planner and budget (not with the experts' longer training).
    ``ckpt_dir`` and ``progress`` as ``reoptimize_all``'s.

    Returns the ground-truth losses, ``[S, P]``.
    """
    _, p_i, _ = grid_index(cfg, 1)
    keys = grid_keys(cfg, 15, 0, 1)  # one reference for every algorithm: index 0's keys
    tasks = take(data.test_tasks, p_i)
    out = _fresh_ppo(
        cfg, env, "ground-truth reoptimisation", keys, tasks,
        mesh=mesh, ckpt=ckpt_dir, progress=progress,
    )  # fmt: skip
    return np.asarray(out).reshape(cfg.seeds, cfg.n_eval_tasks)


def reoptimize_all(
    spec: AlgorithmSpec,
    cfg: ExperimentConfig,
    env,
    data: Data,
    airl_states,
    mesh=None,
    *,
    ckpt_dir=None,
    progress=None,
):
    """A fresh PPO on each learned (base) reward of the chosen k's, in blocks of iterations
    (``progress(done, iterations, restored)`` after each, and once for a restored count).
    With ``ckpt_dir`` the PPO states are checkpointed between blocks and a rerun continues
    from the latest one, to the losses of an uninterrupted run.

    Returns the ground-truth losses, ``[S, P, R]``.
    """
    idx = [cfg.shots.index(k) for k in cfg.reoptimize_shots]
    R = len(idx)
    s_i, p_i, r_i = grid_index(cfg, R)
    k_i = np.asarray(idx)[r_i]
    rvars = jax.tree.map(lambda x: x[s_i, p_i, k_i], airl_states)

    def g(state, traj):
        reward = algorithms.learned_reward(spec, cfg.meta, state)
        return reward(traj.obs, traj.action, traj.next_obs, traj.terminated)[1]

    out = _fresh_ppo(
        cfg, env, f"{spec.name} reoptimisation", grid_keys(cfg, 14, spec.rng_index, R),
        take(data.test_tasks, p_i), g, rvars, mesh=mesh, ckpt=ckpt_dir, progress=progress,
    )  # fmt: skip
    return np.asarray(unflat_grid(cfg, R, out))


def epic_all(spec: AlgorithmSpec, cfg: ExperimentConfig, env, data: Data, airl_states, mesh=None):
    """EPIC distance of every adapted reward (its base reward g) to the true reward, on each
    adaptation task's coverage distribution (``metairl_jax.epic.coverage``, from all of the
    task's demos): ``[S, P, n_shots]``, or ``None`` where the env has no ``reward_model``."""
    if not epic.has_ground_truth(env):
        return None
    s_i, p_i, k_i = grid_index(cfg, len(cfg.shots))
    rvars = jax.tree.map(lambda x: x[s_i, p_i, k_i], airl_states)
    base = data_key(cfg, 4)
    keys = jax.vmap(lambda p: jax.random.fold_in(base, p))(jnp.asarray(p_i))

    def one(key, task, demos, rv):
        def g(obs, action, next_obs):
            term = jnp.zeros(obs.shape[:-1])
            return algorithms.learned_reward(spec, cfg.meta, rv)(obs, action, next_obs, term)[1]

        return epic.ground_truth_distance(env, task, demos, g, cfg.meta.airl.ppo.gamma, key)

    out = sharded(jax.vmap(one), 4, mesh)(
        keys, take(data.test_tasks, p_i), data.run_test_demos(s_i, p_i), rvars
    )
    return np.asarray(unflat_grid(cfg, len(cfg.shots), out))
