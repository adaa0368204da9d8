"""Meta-training over seeds: every seed's meta-state vmapped, chunk by chunk, and the
separate single-task AIRL runs that give r̂ where an algorithm reads it."""

from __future__ import annotations

import math
import time
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax import algorithms
from metairl_jax.algorithms import AlgorithmSpec
from metairl_jax.parallel import sharded
from metairl_jax.types import Demos

from . import stage as stages
from .config import ExperimentConfig
from .data import Data, seed_keys


def fit_contexts(
    cfg: ExperimentConfig,
    env,
    keys,
    tasks,
    demos: Demos,
    n_demos,
    *,
    name: str = "single-task AIRL",
    mesh=None,
    progress=None,
    ckpt_dir=None,
    per_seed: bool = False,
    seed_demos: bool = False,
):
    """The separate single-task AIRL runs behind ``meta.context.source="airl"``, all vmapped
    (sharded over ``mesh``) and run ``eval_every`` iterations a piece, so ``progress(done,
    n_iterations, steps/s)`` reports between pieces (``steps/s`` None: ``done`` restored) and
    ``ckpt_dir`` checkpoints them (a resumed run continues where it stopped and ends as an
    uninterrupted one would: the iteration keys depend on their index only).

    One run per key along ``keys``' leading axis with its own ``tasks``, ``demos`` and
    ``n_demos`` — or, ``per_seed``, ``keys [S, n_tasks]`` on the one training set (``tasks``,
    ``demos [n_tasks, K, T]``, scalar ``n_demos``), so it is not copied per seed
    (``seed_demos``: each seed's own ``demos [S, n_tasks, K, T]``).

    Returns the fitted rewards (leading axes those of ``keys``).
    """
    fitter = algorithms.make_context_airl(cfg.meta, env)
    init = jax.vmap(fitter.init)
    pieces: dict[int, Any] = {}

    def piece(n: int):
        if n not in pieces:
            # demos before tasks: the arguments sharded over seeds come first
            def run(state, key, demo, task, k, start):
                return fitter.run(state, task, demo, k, key, start, n)

            if per_seed:  # over training tasks, then seeds (the training set shared)
                f = jax.vmap(run, in_axes=(0, 0, 0, 0, None, None))
                demo_axis = 0 if seed_demos else None
                f = jax.vmap(f, in_axes=(0, 0, demo_axis, None, None, None))
                n_batched = 3 if seed_demos else 2
            else:
                f, n_batched = jax.vmap(run, in_axes=(0, 0, 0, 0, 0, None)), 5
            pieces[n] = sharded(f, n_batched, mesh)
        return pieces[n]

    n_runs = math.prod(keys.shape[:-1])

    def step(state, start, n):
        t0 = time.perf_counter()
        state = piece(n)(state, keys, demos, tasks, n_demos, jnp.asarray(start))
        return state, n_runs * n * fitter.steps_per_iteration / (time.perf_counter() - t0)

    def report(done, sps, dt):
        if progress is not None:
            progress(done, fitter.n_iterations, None if dt is None else sps)

    start = jax.vmap(init)(keys) if per_seed else init(keys)
    stage = stages.Stage(
        name, fitter.n_iterations, cfg.meta.eval_every, ckpt_dir, stages.SAVE_EVERY_S
    )
    return stage.run(start, step, progress=report).reward


class MetaTrainer:
    """Meta-training of all seeds of one algorithm, chunk by chunk (one jitted call each)."""

    def __init__(self, spec: AlgorithmSpec, cfg: ExperimentConfig, env, data: Data, mesh=None):
        self.spec, self.cfg, self.env, self.data, self.mesh = spec, cfg, env, data, mesh
        self.index = self.spec.rng_index
        n_tasks = cfg.n_train_tasks

        def init(k, tasks, demos, context):
            return algorithms.init_meta_state(
                self.spec, cfg.meta, env, k, n_tasks, tasks=tasks, demos=demos, context=context
            )

        demo_axis = 0 if data.seed_demos else None
        self._init = jax.jit(jax.vmap(init, in_axes=(0, None, demo_axis, 0)))
        self._chunks: dict[int, Any] = {}

    def _init_args(self):
        return seed_keys(self.cfg, 11, self.index), self.data.train_tasks, self.data.train_demos

    def init(self, progress=None, ckpt_dir=None):
        """Every seed's meta-state before meta-training. With ``context.source="airl"`` this
        first runs the single-task AIRL of every training task (``fit_contexts``: its
        ``progress`` and checkpoints in ``ckpt_dir``)."""
        keys, tasks, demos = self._init_args()
        context = None
        if algorithms.uses_airl_context(self.spec, self.cfg.meta):
            n_tasks = self.cfg.n_train_tasks
            context = fit_contexts(
                self.cfg,
                self.env,
                jax.vmap(lambda k: algorithms.context_keys(k, n_tasks))(keys),
                tasks,
                demos,
                demos.obs.shape[-3],
                name=f"{self.spec.name} single-task AIRL on the training tasks",
                mesh=self.mesh,
                progress=progress,
                ckpt_dir=ckpt_dir,
                per_seed=True,
                seed_demos=self.data.seed_demos,
            )
        return self._init(keys, tasks, demos, context)

    def like(self):
        """``init()``'s structure, shapes and dtypes without computing it (a restore target)."""
        return jax.eval_shape(self._init, *self._init_args(), None)

    def chunk_fn(self, n: int):
        if n not in self._chunks:
            fn = algorithms.make_meta_chunk(self.spec, self.cfg.meta, self.env, n)
            if self.data.seed_demos:  # (ms, keys, demos, tasks): the first three per seed
                f = jax.vmap(lambda m, k, d, t: fn(m, k, t, d), in_axes=(0, 0, 0, None))
                self._chunks[n] = sharded(f, 3, self.mesh)
            else:
                f = jax.vmap(fn, in_axes=(0, 0, None, None))
                self._chunks[n] = sharded(f, 2, self.mesh)
        return self._chunks[n]

    def chunk_keys(self, chunk_index: int) -> jax.Array:
        base = seed_keys(self.cfg, 12, self.index)
        return jax.vmap(lambda k: jax.random.fold_in(k, chunk_index))(base)

    def run_chunk(self, ms, chunk_index: int, n: int):
        keys, tasks, demos = (
            self.chunk_keys(chunk_index),
            self.data.train_tasks,
            self.data.train_demos,
        )
        if self.data.seed_demos:
            return self.chunk_fn(n)(ms, keys, demos, tasks)
        return self.chunk_fn(n)(ms, keys, tasks, demos)


def meta_chunks(spec: AlgorithmSpec, cfg: ExperimentConfig) -> int:
    """Meta-training's chunks of ``cfg.chunk`` meta-iterations (0: nothing meta-trains)."""
    return math.ceil(cfg.meta.meta_iterations / cfg.chunk) if spec.meta_trains else 0


def meta_train_all(
    spec: AlgorithmSpec,
    cfg: ExperimentConfig,
    env,
    data: Data,
    *,
    mesh=None,
    progress=None,
    ckpt_dir=None,
    context_progress=None,
    context_ckpt_dir=None,
    check=None,
    init_progress=None,
):
    """Every seed's meta-training of ``spec``, ``cfg.chunk`` meta-iterations per jitted call.

    ``progress(chunk, (n, metrics), seconds)`` after each chunk (``seconds`` None: ``chunk``
    restored); ``check(chunk, n, metrics)`` may raise on bad metrics before the chunk is kept.
    With ``ckpt_dir`` every chunk is checkpointed and a resumed call ends as an uninterrupted
    one would (each chunk's keys depend on its index only); ``context_progress`` and
    ``context_ckpt_dir`` are those of the r̂ fits before it (``MetaTrainer.init``);
    ``init_progress(seconds)`` once the initial state is computed (not when restored), which
    for some algorithms is itself a long fit (PEMIRL's pretraining).

    Returns ``(meta-states [seeds, ...], chunks restored)``.
    """
    trainer = MetaTrainer(spec, cfg, env, data, mesh)
    if ckpt_dir is not None and stages.has_checkpoint(ckpt_dir):
        ms = trainer.like()  # restored by the stage: the initial state (maybe costly) is skipped
    else:
        t0 = time.perf_counter()
        ms = trainer.init(context_progress, context_ckpt_dir)
        if init_progress is not None:
            jax.block_until_ready(ms)  # timed to its end, not to its dispatch
            init_progress(time.perf_counter() - t0)

    def step(ms, c, _):
        n = min(cfg.chunk, cfg.meta.meta_iterations - c * cfg.chunk)
        new, metrics = trainer.run_chunk(ms, c, n)
        metrics = jax.tree.map(np.asarray, metrics)
        if check is not None:
            check(c, n, metrics)
        return new, (n, metrics)

    n_chunks = meta_chunks(spec, cfg)
    stage = stages.Stage(f"{spec.name} meta-training", n_chunks, 1, ckpt_dir, max_to_keep=2)
    return stage.run(ms, step, progress=progress), stage.restored
