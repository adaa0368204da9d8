"""The protocol's data: task splits, RNG streams, and the seeds × tasks × k run grid.

RNG scheme (documented so results can be reproduced by hand):
  * data key ``PRNGKey(data_seed)``: ``fold_in(·, 0)`` samples the tasks (the first
    ``n_train_tasks`` train, the rest test), ``fold_in(·, 3)`` the validation tasks (appended
    after them), ``fold_in(·, 1)`` trains the experts, ``fold_in(·, 2)`` rolls out the
    demonstrations;
  * seed key ``PRNGKey(s)`` for learning seed s = 0..seeds−1: ``fold_in(·, 10)`` expert
    training over seeds (``--algo expert``), ``fold_in(·, 11)`` meta-training init,
    ``fold_in(·, 12)`` meta-training iterations (split into one key per chunk),
    ``fold_in(·, 13)`` adaptation, ``fold_in(·, 14)`` reoptimisation, ``fold_in(·, 15)`` its
    ground-truth PPO reference. Each algorithm folds in its registry index too
    (``AlgorithmSpec.rng_index``);
  * data key ``fold_in(·, 4)``, then the adaptation task's index: EPIC's coverage samples
    (the same for every algorithm, seed and k).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax.checks import ConfigError
from metairl_jax.envs import make as make_env
from metairl_jax.envs.models import DEFAULT_MODEL
from metairl_jax.types import Demos

from .config import ExperimentConfig


def data_key(cfg: ExperimentConfig, stream: int) -> jax.Array:
    return jax.random.fold_in(jax.random.PRNGKey(cfg.data_seed), stream)


def sample_all_tasks(cfg: ExperimentConfig, env):
    """Training, test and validation tasks, concatenated in that order (leading axis
    ``cfg.n_tasks``). Validation tasks come from their own stream, so adding them leaves the
    training and test tasks as they were."""
    tasks = env.sample_tasks(data_key(cfg, 0), cfg.n_train_tasks + cfg.n_test_tasks)
    if cfg.n_val_tasks:
        val = env.sample_tasks(data_key(cfg, 3), cfg.n_val_tasks)
        tasks = jax.tree.map(lambda a, b: jnp.concatenate([a, b]), tasks, val)
    return tasks


def seed_keys(cfg: ExperimentConfig, stream: int, algo_index: int = 0) -> jax.Array:
    """``[seeds, 2]`` keys for one stream of every learning seed."""
    return jnp.stack(
        [
            jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(s), stream), algo_index)
            for s in range(cfg.first_seed, cfg.first_seed + cfg.seeds)
        ]
    )


def demo_keys(cfg: ExperimentConfig) -> jax.Array:
    """``[seeds, 2]``: the demo key of each learning seed — seed 0 the shared set's
    (``data_key(cfg, 2)``, what demos.npz holds), seed s ≥ 1 folded in by its number."""
    base = data_key(cfg, 2)
    seeds = range(cfg.first_seed, cfg.first_seed + cfg.seeds)
    return jnp.stack([base if s == 0 else jax.random.fold_in(base, s) for s in seeds])


@dataclasses.dataclass
class Data:
    """Training/test tasks, their demonstrations and reference losses (host arrays)."""

    train_tasks: Any
    test_tasks: Any  # the tasks adapted on: test tasks, or validation tasks (eval_split)
    train_demos: Demos
    test_demos: Demos
    meta: dict
    eval_start: int  # index of test_tasks[0] in the task list of ``meta``
    # the demos carry a leading seed axis ([S, n_tasks, K, T]): each seed its own draw
    seed_demos: bool = False

    def seed_train_demos(self, s):
        """Training demos of the run's seed indices ``s`` (``[..., n_tasks, K, T]``)."""
        return take(self.train_demos, s) if self.seed_demos else self.train_demos

    def run_test_demos(self, s_i, p_i):
        """Test demos of the flattened runs (seed index ``s_i``, task ``p_i``)."""
        if self.seed_demos:
            return take(self.test_demos, (s_i, p_i))
        return take(self.test_demos, p_i)

    def test_reference(self) -> tuple[np.ndarray, np.ndarray]:
        """(zero-action loss, reference loss) per adaptation task: the analytic optimum where
        the env has one, else the expert's loss."""
        n = self.eval_start
        m = jax.tree.leaves(self.test_tasks)[0].shape[0]
        return (
            np.asarray(self.meta["zero_action_loss"][n : n + m]),
            np.asarray(self.meta["reference_loss"][n : n + m]),
        )


def split_data(
    cfg: ExperimentConfig, tasks, demos: Demos, meta: dict, seed_axis: bool = False
) -> Data:
    """``demos``: ``[n_tasks, K, T]``, or with ``seed_axis`` ``[S, n_tasks, K, T]``."""
    n, e = cfg.n_train_tasks, slice(cfg.eval_start, cfg.eval_start + cfg.n_eval_tasks)
    lead = (slice(None),) if seed_axis else ()
    return Data(
        train_tasks=take(tasks, slice(0, n)),
        test_tasks=take(tasks, e),
        train_demos=take(demos, (*lead, slice(0, n), slice(0, cfg.train_demos))),
        test_demos=take(demos, (*lead, e, slice(0, cfg.test_demos))),
        meta=meta,
        eval_start=cfg.eval_start,
        seed_demos=seed_axis,
    )


def take(tree, sl):
    return jax.tree.map(lambda x: x[sl], tree)


def flat_runs(keys: jax.Array, tasks, n_tasks: int):
    """Seeds × tasks flattened into one run axis (seed-major): ``(keys [S·n], tasks [S·n])``."""
    S = keys.shape[0]
    flat_keys = jax.vmap(lambda k: jax.random.split(k, n_tasks))(keys).reshape(S * n_tasks, 2)
    flat_tasks = jax.tree.map(lambda x: jnp.concatenate([x] * S, 0), tasks)
    return flat_keys, flat_tasks


def grid_index(cfg: ExperimentConfig, n_inner: int):
    """Seed, test-task and inner (k) index of every flattened run, seed-major."""
    S, P = cfg.seeds, cfg.n_eval_tasks
    grid = np.indices((S, P, n_inner)).reshape(3, -1)
    return grid[0], grid[1], grid[2]


def grid_keys(cfg: ExperimentConfig, stream: int, index: int, n_inner: int) -> jax.Array:
    keys = seed_keys(cfg, stream, index)
    P = cfg.n_eval_tasks
    return jax.vmap(lambda k: jax.random.split(k, P * n_inner))(keys).reshape(-1, 2)


def unflat_grid(cfg: ExperimentConfig, n_inner: int, tree):
    return jax.tree.map(
        lambda x: x.reshape(cfg.seeds, cfg.n_eval_tasks, n_inner, *x.shape[1:]), tree
    )


def build_env(cfg: ExperimentConfig):
    """The env of ``cfg``: its name, PointMassFriction's friction range, the MuJoCo model."""
    kwargs = {}
    if cfg.friction_range is not None:
        if cfg.env != "point_mass_friction":
            raise ConfigError(
                f"friction_range (--friction-range) applies to point_mass_friction, not {cfg.env}"
            )
        kwargs["friction_range"] = tuple(cfg.friction_range)
    if cfg.env_model:
        kwargs["model"] = cfg.env_model
    return make_env(cfg.env, **kwargs)


def env_model(cfg: ExperimentConfig) -> str | None:
    """The MuJoCo model a run simulates (its config's, else the env's default); None without."""
    return cfg.env_model or DEFAULT_MODEL.get(cfg.env)
