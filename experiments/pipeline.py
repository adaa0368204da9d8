"""The experiment pipeline: demos → meta-training → k-shot adaptation → reoptimisation.

RNG scheme (documented so results can be reproduced by hand):
  * data key ``PRNGKey(data_seed)``: ``fold_in(·, 0)`` samples the tasks (the first
    ``n_train_tasks`` train, the rest test), ``fold_in(·, 3)`` the validation tasks (appended
    after them), ``fold_in(·, 1)`` trains the experts, ``fold_in(·, 2)`` rolls out the
    demonstrations;
  * seed key ``PRNGKey(s)`` for learning seed s = 0..seeds−1: ``fold_in(·, 10)`` expert
    training under ``--algo expert``, ``fold_in(·, 11)`` meta-training init, ``fold_in(·, 12)``
    meta-training iterations (split into one key per chunk), ``fold_in(·, 13)`` adaptation,
    ``fold_in(·, 14)`` reoptimisation, ``fold_in(·, 15)`` its ground-truth PPO reference.
    Each algorithm folds in its registry index too (``AlgorithmSpec.rng_index``);
  * data key ``fold_in(·, 4)``, then the adaptation task's index: EPIC's coverage samples
    (the same for every algorithm, seed and k).
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from metairl_jax import algorithms, epic
from metairl_jax.airl import base_reward, shaped_reward
from metairl_jax.demos import collect_demos, load_demos, save_demos, task_dict, tasks_from_meta
from metairl_jax.envs import make as make_env
from metairl_jax.evaluate import normalized_score
from metairl_jax.expert import expert_policy, make_expert
from metairl_jax.parallel import make_mesh, map_runs, run_group, sharded
from metairl_jax.types import Demos

from .presets import ConfigError, ExperimentConfig, flat_fields, to_dict
from .stage import Stage


def algo_choices() -> tuple[str, ...]:
    """What ``--algo`` takes: the registry's names (a plug-in's too), ``expert``, ``all`` and
    ``extended``."""
    return ("expert", *algorithms.names(), "all", "extended")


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


def build_env(cfg: ExperimentConfig):
    kwargs = {}
    if cfg.friction_range is not None:
        if cfg.env != "point_mass_friction":
            raise ConfigError("--friction-range applies to point_mass_friction only")
        kwargs["friction_range"] = tuple(cfg.friction_range)
    if cfg.env_model:
        kwargs["model"] = cfg.env_model
    return make_env(cfg.env, **kwargs)


def env_model(cfg: ExperimentConfig) -> str | None:
    """The MuJoCo model a run simulates (its config's, else the env's default); None without."""
    from metairl_jax.envs.models import DEFAULT_MODEL

    return cfg.env_model or DEFAULT_MODEL.get(cfg.env)


def validate(cfg: ExperimentConfig, algos: tuple[str, ...]) -> None:
    """Checks the config before anything is compiled (``ExperimentConfig.check`` and the
    configs inside it); raises ``ConfigError`` naming the fix."""
    try:
        cfg.check(algos)
    except ConfigError:
        raise
    except ValueError as e:
        raise ConfigError(str(e)) from None


# What a run may change against the run whose meta-training it reuses (``--meta-from``): only
# what acts after meta-training. Everything else (tasks, demos, seeds, chunking: the keys come
# per chunk) must match, or the restored meta-state would not be the one this config trains.
TEST_TIME_FIELDS = (
    "eval_split",
    "adapt_group",
    "reoptimize",
    "reoptimize_shots",
    "reopt",
    "meta.adapt_timesteps",
    "meta.eval_every",
    "meta.eval_episodes",
    "meta.adapt_disc_anneal",
    "meta.meta_airl_frozen_fraction",
)


def meta_training_differences(cfg: ExperimentConfig, other: ExperimentConfig) -> list[str]:
    """Config fields (dotted) that differ between two runs and act on meta-training."""
    a, b = flat_fields(to_dict(cfg)), flat_fields(to_dict(other))
    return sorted(
        k
        for k in a.keys() | b.keys()
        if a.get(k) != b.get(k)
        and not any(k == f or k.startswith(f + ".") for f in TEST_TIME_FIELDS)
    )


def check_budget_divisible(cfg: ExperimentConfig, env) -> None:
    """PPO minibatches must split each batch exactly."""
    for label, ppo in (
        ("expert", cfg.expert.ppo),
        ("reopt", cfg.reopt.ppo),
        ("meta.airl", cfg.meta.airl.ppo),
    ):
        steps = ppo.n_envs * env.episode_length
        if steps % ppo.num_minibatches:
            raise ConfigError(
                f"{label}: a batch of {steps} steps ({ppo.n_envs} envs × {env.episode_length}) "
                f"is not divisible into {ppo.num_minibatches} minibatches"
            )


def check_adaptation_budget(cfg: ExperimentConfig, env, algos: tuple[str, ...]) -> list[str]:
    """Each algorithm's test-time AIRL must fit at least one evaluation block (``eval_every``
    iterations) into ``meta.adapt_timesteps``; found before meta-training, not after it.
    Returns a note for each algorithm whose budget is rounded down to whole blocks (the run
    logs them), since the steps beyond the last whole block are not used."""
    notes = []
    for algo in algos:
        if algo == "expert":
            continue
        budget = algorithms.make_budget(algorithms.get(algo), cfg.meta, env)
        try:
            budget.check(f"{algo} on {cfg.env}")
        except ValueError as e:
            raise ConfigError(str(e)) from None
        note = budget.rounding_note(algo)
        if note:
            notes.append(note)
    return notes


def check_context_settings(cfg: ExperimentConfig, algos: tuple[str, ...]) -> list[str]:
    """A note (the run logs it) for each algorithm of the run that reads no r̂ while an r̂
    setting (``meta.context_source``, ``context_reward``, ``context_airl_timesteps``) is
    changed from its default: it ignores them, as an ``--algo extended`` run needs."""
    m, default = cfg.meta, algorithms.MetaConfig()
    changed = [
        f"meta.{f}={getattr(m, f)}"
        for f in ("context_source", "context_reward", "context_airl_timesteps")
        if getattr(m, f) != getattr(default, f)
    ]
    if not changed:
        return []
    ignore = [
        a
        for a in algos
        if a != "expert"
        and algorithms.airl_config_for(algorithms.get(a), m).context_reward == "none"
    ]
    if not ignore:
        return []
    return [
        f"{', '.join(changed)}: ignored by {', '.join(ignore)} (no r̂ input; it applies to "
        "meta_rnn_reward, and to meta_attention with meta.attention_reward=true)"
    ]


# ----------------------------------------------------------------------------- data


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
        return _take(self.train_demos, s) if self.seed_demos else self.train_demos

    def run_test_demos(self, s_i, p_i):
        """Test demos of the flattened runs (seed index ``s_i``, task ``p_i``)."""
        if self.seed_demos:
            return _take(self.test_demos, (s_i, p_i))
        return _take(self.test_demos, p_i)

    def test_reference(self) -> tuple[np.ndarray, np.ndarray]:
        """(zero-action loss, reference loss) per adaptation task: the analytic optimum where
        the env has one, else the expert's loss."""
        n = self.eval_start
        m = jax.tree.leaves(self.test_tasks)[0].shape[0]
        return (
            np.asarray(self.meta["zero_action_loss"][n : n + m]),
            np.asarray(self.meta["reference_loss"][n : n + m]),
        )


def _take(tree, sl):
    return jax.tree.map(lambda x: x[sl], tree)


def _flat_runs(keys: jax.Array, tasks, n_tasks: int):
    """Seeds × tasks flattened into one run axis (seed-major): ``(keys [S·n], tasks [S·n])``."""
    S = keys.shape[0]
    flat_keys = jax.vmap(lambda k: jax.random.split(k, n_tasks))(keys).reshape(S * n_tasks, 2)
    flat_tasks = jax.tree.map(lambda x: jnp.concatenate([x] * S, 0), tasks)
    return flat_keys, flat_tasks


def expert_ckpt(out: Path) -> Path:
    """Where a run folder's expert training keeps its per-chunk checkpoints."""
    return Path(out) / "checkpoints" / "experts_training"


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


def train_experts(cfg: ExperimentConfig, env, tasks, keys, progress=None, mesh=None, ckpt_dir=None):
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
    run_keys, run_tasks = _flat_runs(keys, tasks, n_tasks)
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


def expert_demos(
    cfg: ExperimentConfig, env, policy_vars, tasks, n_demos: int, key, mesh=None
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
        jax.vmap(lambda pv, t, k: collect_demos(policy, pv, env, t, k, n_demos, det)), 3, mesh
    )


def demo_keys(cfg: ExperimentConfig) -> jax.Array:
    """``[seeds, 2]``: the demo key of each learning seed — seed 0 the shared set's
    (``data_key(cfg, 2)``, what demos.npz holds), seed s ≥ 1 folded in by its number."""
    base = data_key(cfg, 2)
    seeds = range(cfg.first_seed, cfg.first_seed + cfg.seeds)
    return jnp.stack([base if s == 0 else jax.random.fold_in(base, s) for s in seeds])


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


def reference_losses(env, tasks, expert_loss: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    zero = np.asarray(env.zero_action_loss(tasks))
    if hasattr(env, "optimal_loss"):
        ref = np.asarray(env.optimal_loss(tasks))
    else:
        ref = expert_loss
    return zero, ref


def expert_quality(env, expert_loss, zero, ref) -> str:
    """One log phrase on how good the experts are. With an analytic optimum (PointMass) that
    is the normalised score; without one the experts are the reference (score 1 by
    definition), so the phrase gives their loss as a fraction of the zero-action loss."""
    if hasattr(env, "optimal_loss"):
        return f"normalised score min {normalized_score(expert_loss, zero, ref).min():.3f}"
    frac = np.asarray(expert_loss) / np.asarray(zero)
    return f"loss / zero-action loss median {np.median(frac):.3f}, max {frac.max():.3f}"


EXPERTS_VERSION = 1


def _experts_identity(cfg: ExperimentConfig) -> dict:
    """What must match for stored experts to stand in for training them again."""
    from .presets import to_dict

    return {
        "env": cfg.env,
        "data_seed": cfg.data_seed,
        "n_train_tasks": cfg.n_train_tasks,
        "n_tasks": cfg.n_tasks,
        "friction_range": list(cfg.friction_range) if cfg.friction_range else None,
        # experts of another MuJoCo model (brax's cheetah, the feet-only Ant) do not stand in
        "env_model": env_model(cfg),
        "expert": to_dict(cfg.expert),
    }


def train_best_experts(
    cfg: ExperimentConfig, env, tasks, keys, progress=None, mesh=None, ckpt_dir=None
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
    states, final, curves = train_experts(cfg, env, tasks, run_keys, progress, mesh, ckpt_dir)
    per_seed = lambda x: x.reshape(S, R, *x.shape[1:])  # noqa: E731
    final = per_seed(np.asarray(final))
    best = np.argmin(final, axis=1)  # [S, n]
    s_idx, t_idx = np.arange(S)[:, None], np.arange(final.shape[2])[None, :]
    pick = lambda x: per_seed(x)[s_idx, best, t_idx]  # noqa: E731
    return jax.tree.map(pick, states), final[s_idx, best, t_idx], pick(np.asarray(curves)), final


def save_experts(
    out: Path, cfg: ExperimentConfig, policy_vars, expert_loss, restart_losses=None
) -> None:
    """One expert per task (``policy_vars`` leaves ``[n_tasks, ...]``): an orbax checkpoint in
    ``out/experts`` plus ``out/experts.json`` (the config they came from and their losses), so
    ``--experts out`` rolls out demos again without training."""
    from metairl_jax.checkpoint import Checkpointer
    from metairl_jax.fileio import atomic_write_json

    ckpt = Checkpointer(out / "experts", max_to_keep=1)
    ckpt.save(0, jax.tree.map(np.asarray, policy_vars))
    ckpt.close()
    atomic_write_json(
        out / "experts.json",
        {
            "format_version": EXPERTS_VERSION,
            **_experts_identity(cfg),
            "expert_loss": np.asarray(expert_loss).tolist(),
            **(
                {"restart_losses": np.asarray(restart_losses).tolist()}
                if restart_losses is not None and len(restart_losses) > 1
                else {}
            ),
        },
    )


def load_experts(cfg: ExperimentConfig, env, path: str | Path):
    """Restores ``save_experts``' experts for ``cfg``'s tasks: ``(policy_vars [n], losses [n])``.

    Raises ``ConfigError`` naming what does not match (env, data seed, task counts, expert
    config) or what is missing or damaged.
    """
    import json

    from metairl_jax.checkpoint import Checkpointer, CheckpointError

    folder = Path(path)
    info_path = folder / "experts.json"
    if not info_path.is_file() or not (folder / "experts").is_dir():
        raise ConfigError(
            f"--experts {folder}: no experts.json and experts/ there (a run folder of "
            "--algo expert or of any run that trained experts)"
        )
    try:
        info = json.loads(info_path.read_text())
        losses = np.asarray(info["expert_loss"], np.float32)
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as e:
        raise ConfigError(f"--experts {folder}: experts.json is unreadable ({e})") from None
    if info.get("format_version") != EXPERTS_VERSION:
        raise ConfigError(
            f"--experts {folder}: format version {info.get('format_version')}, this version "
            f"reads {EXPERTS_VERSION}"
        )
    want = _experts_identity(cfg)
    for key, value in want.items():
        if info.get(key) != value:
            shown = "the expert config" if key == "expert" else f"{key}={info.get(key)!r}"
            hint = (
                " (an --algo expert run trains --tasks + --test-tasks tasks; give it this "
                "run's --test-tasks)"
                if key == "n_tasks"
                else ""
            )
            raise ConfigError(
                f"--experts {folder}: stored experts have {shown}, this run needs "
                + ("another expert config" if key == "expert" else f"{key}={value!r}")
                + hint
            )
    if losses.shape != (cfg.n_tasks,):
        raise ConfigError(f"--experts {folder}: expert_loss has {losses.size} entries")
    init, _, _ = make_expert(cfg.expert, env)
    like = jax.eval_shape(jax.vmap(init), jax.random.split(jax.random.PRNGKey(0), cfg.n_tasks))
    ckpt = Checkpointer(folder / "experts", max_to_keep=1)
    try:
        step = ckpt.latest_step()
        if step is None:
            raise ConfigError(f"--experts {folder}: experts/ holds no complete checkpoint")
        try:
            pv = ckpt.restore(step, like.policy)
        except CheckpointError as e:
            raise ConfigError(f"--experts {folder}: {e}") from None
    finally:
        ckpt.close()
    return pv, losses


def make_data(
    cfg: ExperimentConfig,
    env,
    out: Path,
    progress=None,
    log=print,
    mesh=None,
    experts: tuple | None = None,
) -> Data:
    """Samples tasks, trains one expert per task (data seed) or takes ``experts`` (what
    ``load_experts`` returns), rolls out and saves demos."""
    tasks = sample_all_tasks(cfg, env)
    if experts is None:
        keys = data_key(cfg, 1)[None]
        states, final, _, tries = train_best_experts(
            cfg, env, tasks, keys, progress, mesh, expert_ckpt(out)
        )
        policy_vars, expert_loss = _take(states, 0).policy, final[0]
        save_experts(out, cfg, policy_vars, expert_loss, tries[0])
    else:
        policy_vars, expert_loss = experts
    demos = expert_demos(cfg, env, policy_vars, tasks, cfg.demos_per_task, data_key(cfg, 2), mesh)
    zero, ref = reference_losses(env, tasks, expert_loss)
    meta = demo_meta(cfg, env, tasks, expert_loss, zero, ref)
    save_demos(out / "demos", demos, meta)
    quality = expert_quality(env, expert_loss, zero, ref)
    log(f"experts: {quality}, demos saved to {out / 'demos.npz'}")
    if cfg.seed_demos and cfg.seeds > 1:
        demos = seed_expert_demos(cfg, env, policy_vars, tasks, cfg.demos_per_task, mesh)
        for i, seed in enumerate(range(cfg.first_seed, cfg.first_seed + cfg.seeds)):
            if seed:  # seed 0's are demos.npz
                save_demos(out / f"demos_seed{seed}", _take(demos, i), meta)
        log(f"each of the {cfg.seeds} seeds draws its own demos from the experts (demos_seedS.npz)")
        return split_data(cfg, tasks, demos, meta, seed_axis=True)
    return split_data(cfg, tasks, demos, meta)


def _seed_demo_files(cfg: ExperimentConfig, path: str) -> list[Path] | None:
    """Each seed's demo file beside ``path`` (seed 0: ``path`` itself), or None when one is
    missing (a demo set from elsewhere, or a run written before seeds drew their own)."""
    base = Path(path).with_suffix("")
    files = [
        base if s == 0 else base.with_name(f"{base.name}_seed{s}")
        for s in range(cfg.first_seed, cfg.first_seed + cfg.seeds)
    ]
    ok = all(f.with_suffix(".npz").is_file() for f in files)
    return files if ok and cfg.seed_demos and cfg.seeds > 1 else None


def split_data(
    cfg: ExperimentConfig, tasks, demos: Demos, meta: dict, seed_axis: bool = False
) -> Data:
    """``demos``: ``[n_tasks, K, T]``, or with ``seed_axis`` ``[S, n_tasks, K, T]``."""
    n, e = cfg.n_train_tasks, slice(cfg.eval_start, cfg.eval_start + cfg.n_eval_tasks)
    lead = (slice(None),) if seed_axis else ()
    return Data(
        train_tasks=_take(tasks, slice(0, n)),
        test_tasks=_take(tasks, e),
        train_demos=_take(demos, (*lead, slice(0, n), slice(0, cfg.train_demos))),
        test_demos=_take(demos, (*lead, e, slice(0, cfg.test_demos))),
        meta=meta,
        eval_start=cfg.eval_start,
        seed_demos=seed_axis,
    )


def read_data(cfg: ExperimentConfig, env, path: str) -> Data:
    """Loads ``--demos PATH`` and checks it covers the config's tasks and shots."""
    demos, meta = load_demos(path, env)
    tasks = tasks_from_meta(env, meta)
    n_train = meta.get("n_train", cfg.n_train_tasks)
    if n_train != cfg.n_train_tasks or meta["n_tasks"] < cfg.n_tasks:
        raise ConfigError(
            f"demo file {path} has {meta['n_tasks']} tasks ({n_train} for training); the config "
            f"needs {cfg.n_train_tasks} training + {cfg.n_test_tasks} test + {cfg.n_val_tasks} "
            "validation tasks (set --tasks/--test-tasks/--val-tasks to match)"
        )
    if meta["n_demos"] < cfg.demos_per_task:
        raise ConfigError(
            f"demo file {path} has {meta['n_demos']} demos per task; k up to {cfg.test_demos} "
            f"and {cfg.train_demos} per training task need {cfg.demos_per_task} "
            "(lower --shots or --set train_demos=N)"
        )
    for key in ("reference_loss", "zero_action_loss"):
        if not isinstance(meta.get(key), list) or len(meta[key]) != meta["n_tasks"]:
            raise ConfigError(f"demo metadata of {path} lacks {key!r} for every task")
    files = _seed_demo_files(cfg, path)
    if files is not None:  # a run folder's own demos: every seed's draw
        sets = [demos if f == Path(path).with_suffix("") else load_demos(f, env)[0] for f in files]
        stacked = jax.tree.map(lambda *xs: np.stack(xs), *sets)
        return split_data(cfg, tasks, stacked, meta, seed_axis=True)
    return split_data(cfg, tasks, demos, meta)


# ----------------------------------------------------------------------------- algorithms


def budget(spec, cfg: ExperimentConfig, env) -> algorithms.Budget:
    """The algorithm's env steps under this run's config, its training tasks' separate AIRL
    runs counted."""
    return algorithms.make_budget(spec, cfg.meta, env, cfg.n_train_tasks)


def context_ckpt(out: Path, algo: str, part: str) -> Path:
    """Where a run folder keeps ``algo``'s separate single-task AIRL runs for r̂ (``part``:
    ``train`` before meta-training, ``adapt`` before the adaptation)."""
    return Path(out) / "checkpoints" / f"{algo}_context_{part}"


def fit_contexts(
    name: str,
    cfg: ExperimentConfig,
    env,
    keys,
    tasks,
    demos: Demos,
    n_demos,
    mesh=None,
    progress=None,
    ckpt_dir=None,
    per_seed: bool = False,
    seed_demos: bool = False,
):
    """The separate single-task AIRL runs behind ``meta.context_source="airl"``, all vmapped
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
    stage = Stage(name, fitter.n_iterations, cfg.meta.eval_every, ckpt_dir, ADAPT_SAVE_EVERY_S)
    return stage.run(start, step, progress=report).reward


class MetaTrainer:
    """Meta-training of all seeds of one algorithm, chunk by chunk (one jitted call each)."""

    def __init__(self, algo: str, cfg: ExperimentConfig, env, data: Data, mesh=None):
        self.algo, self.cfg, self.env, self.data, self.mesh = algo, cfg, env, data, mesh
        self.spec = algorithms.get(algo)
        self.index = self.spec.rng_index
        n_tasks = cfg.n_train_tasks

        def init(k, tasks, demos, context):
            return algorithms.init_meta_state(
                self.spec, cfg.meta, env, k, n_tasks, tasks, demos, context
            )

        demo_axis = 0 if data.seed_demos else None
        self._init = jax.jit(jax.vmap(init, in_axes=(0, None, demo_axis, 0)))
        self._chunks: dict[int, Any] = {}

    def _init_args(self):
        return seed_keys(self.cfg, 11, self.index), self.data.train_tasks, self.data.train_demos

    def init(self, progress=None, ckpt_dir=None):
        """Every seed's meta-state before meta-training. With ``context_source="airl"`` this
        first runs the single-task AIRL of every training task (``fit_contexts``: its
        ``progress`` and checkpoints in ``ckpt_dir``)."""
        keys, tasks, demos = self._init_args()
        context = None
        if algorithms.uses_airl_context(self.spec, self.cfg.meta):
            n_tasks = self.cfg.n_train_tasks
            context = fit_contexts(
                f"{self.algo} single-task AIRL on the training tasks",
                self.cfg,
                self.env,
                jax.vmap(lambda k: algorithms.context_keys(k, n_tasks))(keys),
                tasks,
                demos,
                demos.obs.shape[-3],
                self.mesh,
                progress,
                ckpt_dir,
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


def _runs_index(cfg: ExperimentConfig, n_inner: int):
    """Seed, test-task and inner (k) index of every flattened run, seed-major."""
    S, P = cfg.seeds, cfg.n_eval_tasks
    grid = np.indices((S, P, n_inner)).reshape(3, -1)
    return grid[0], grid[1], grid[2]


def _run_keys(cfg: ExperimentConfig, stream: int, index: int, n_inner: int) -> jax.Array:
    keys = seed_keys(cfg, stream, index)
    P = cfg.n_eval_tasks
    return jax.vmap(lambda k: jax.random.split(k, P * n_inner))(keys).reshape(-1, 2)


def adapt_keys(cfg: ExperimentConfig, algo: str) -> jax.Array:
    """The key of every flattened adaptation run (seed-major, then test task, then k)."""
    return _run_keys(cfg, 13, algorithms.get(algo).rng_index, len(cfg.shots))


def _unflat(cfg: ExperimentConfig, n_inner: int, tree):
    return jax.tree.map(
        lambda x: x.reshape(cfg.seeds, cfg.n_eval_tasks, n_inner, *x.shape[1:]), tree
    )


# An adaptation with ``ckpt_dir`` saves its states at most this often (seconds; and after
# its last block), so short blocks (PointMass on a CPU) don't spend their time in orbax.
ADAPT_SAVE_EVERY_S = 30.0


def adapt_ckpt(out: Path, algo: str) -> Path:
    """Where a run folder keeps ``algo``'s checkpoint of the k-shot adaptation."""
    return Path(out) / "checkpoints" / f"{algo}_adapt"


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


def _adapt_starts(algo, cfg, env, adapter, args, mesh, context_progress, context_ckpt_dir):
    """Every flattened run's starting state (``args``: meta-states, tasks, demos, shots,
    keys); with ``context_source="airl"`` the k demos' own single-task AIRL runs first."""
    _, run_tasks, run_demos, run_shots, keys = args
    if not algorithms.uses_airl_context(algorithms.get(algo), cfg.meta):
        return sharded(jax.vmap(adapter.init), 5, mesh)(*args)
    context = fit_contexts(
        f"{algo} single-task AIRL on the k demos",
        cfg,
        env,
        jax.vmap(lambda k: algorithms.context_keys(k, None))(keys),
        run_tasks,
        run_demos,
        run_shots,
        mesh,
        context_progress,
        context_ckpt_dir,
    )
    return sharded(jax.vmap(adapter.init), 6, mesh)(*args, context)


def adapt_all(
    algo: str,
    cfg: ExperimentConfig,
    env,
    data: Data,
    meta_states,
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
    says so). With ``context_source="airl"``
    each run's separate single-task AIRL comes first (``fit_contexts``, with
    ``context_progress`` and ``context_ckpt_dir``).

    With ``ckpt_dir`` the states and curves so far are checkpointed between blocks (see
    ``ADAPT_SAVE_EVERY_S``), and adaptation continues from the latest checkpoint there: the
    resumed runs end as an uninterrupted adaptation would (each block's keys depend on the
    block index only). A restored block count is reported as ``progress(block, n_blocks,
    None, mean loss)``.

    Returns ``(airl_states, results)`` with leading axes ``[S, P, n_shots]``.
    """
    spec = algorithms.get(algo)
    adapter = algorithms.make_adapter(spec, cfg.meta, env)
    mesh = mesh or make_mesh()
    s_i, p_i, k_i = _runs_index(cfg, len(cfg.shots))
    run_ms = _take(meta_states, s_i)
    run_tasks = _take(data.test_tasks, p_i)
    run_demos = data.run_test_demos(s_i, p_i)
    run_shots = jnp.asarray(cfg.shots)[k_i]
    keys = adapt_keys(cfg, algo)
    args = (run_ms, run_tasks, run_demos, run_shots, keys)
    states = _adapt_starts(algo, cfg, env, adapter, args, mesh, context_progress, context_ckpt_dir)
    n_runs = len(s_i)
    args = (states, run_tasks, run_demos, run_shots, keys, jnp.asarray(0))
    group = adapt_group(cfg, adapter, args, mesh)
    if group is not None and log is not None:
        log(
            f"{algo} adaptation: {-(-n_runs // mesh.size)} runs per device, "
            f"vmapped in groups of {group} to fit the device's memory"
        )
    block = sharded(map_runs(adapter.block, 5, group), 5, mesh)
    evaluate = sharded(map_runs(adapter.evaluate, 3, group), 3, mesh)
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

    stage = Stage(f"{algo} adaptation", adapter.n_points, 1, ckpt_dir, ADAPT_SAVE_EVERY_S)
    carry = stage.run(like(0), step, like, _adapt_report(progress, adapter.n_points))
    states, evals, trains = carry["states"], carry["evals"], carry["trains"]
    res = algorithms.adapt_results(adapter, loss0, evals, trains)
    return _unflat(cfg, len(cfg.shots), states), _unflat(cfg, len(cfg.shots), res)


def reoptimize_ground_truth(cfg: ExperimentConfig, env, data: Data, mesh=None) -> np.ndarray:
    """Table 1's ground-truth row: a fresh PPO with the reoptimisation budget (``cfg.reopt``)
    on the true reward, per seed × adaptation task, so the learned rewards are compared with
    the true one under the same planner and budget (not with the experts' longer training).

    Returns the ground-truth losses, ``[S, P]``.
    """
    init, chunk, final_loss = make_expert(cfg.reopt, env)
    s_i, p_i, _ = _runs_index(cfg, 1)

    def one(key, task):
        k1, k2, k3 = jax.random.split(key, 3)
        state, _ = chunk(init(k1), task, k2, cfg.reopt.iterations)
        return final_loss(state, task, k3)

    keys = _run_keys(cfg, 15, 0, 1)  # one reference for every algorithm: index 0's keys
    out = sharded(jax.vmap(one), 2, mesh)(keys, _take(data.test_tasks, p_i))
    return np.asarray(out).reshape(cfg.seeds, cfg.n_eval_tasks)


def reoptimize_all(algo: str, cfg: ExperimentConfig, env, data: Data, airl_states, mesh=None):
    """A fresh PPO on each learned (base) reward of the chosen k's.

    Returns the ground-truth losses, ``[S, P, R]``.
    """
    spec = algorithms.get(algo)
    acfg = algorithms.airl_config_for(spec, cfg.meta)
    idx = [cfg.shots.index(k) for k in cfg.reoptimize_shots]
    R = len(idx)
    s_i, p_i, r_i = _runs_index(cfg, R)
    k_i = np.asarray(idx)[r_i]
    rvars = jax.tree.map(lambda x: x[s_i, p_i, k_i], airl_states.reward)
    init, chunk, final_loss = make_expert(
        cfg.reopt, env, reward_fn=lambda rv, traj: base_reward(acfg, rv, traj)
    )

    def one(key, task, rv):
        k1, k2, k3 = jax.random.split(key, 3)
        state, _ = chunk(init(k1), task, k2, cfg.reopt.iterations, rv)
        return final_loss(state, task, k3)

    keys = _run_keys(cfg, 14, algorithms.get(algo).rng_index, R)
    out = sharded(jax.vmap(one), 3, mesh)(keys, _take(data.test_tasks, p_i), rvars)
    return np.asarray(_unflat(cfg, R, out))


def epic_all(algo: str, cfg: ExperimentConfig, env, data: Data, airl_states, mesh=None):
    """EPIC distance of every adapted reward (its base reward g) to the true reward, on each
    adaptation task's coverage distribution (``metairl_jax.epic.coverage``, from all of the
    task's demos): ``[S, P, n_shots]``, or ``None`` where the env has no ``reward_model``."""
    if not epic.has_ground_truth(env):
        return None
    acfg = algorithms.airl_config_for(algorithms.get(algo), cfg.meta)
    s_i, p_i, k_i = _runs_index(cfg, len(cfg.shots))
    rvars = jax.tree.map(lambda x: x[s_i, p_i, k_i], airl_states.reward)
    base = data_key(cfg, 4)
    keys = jax.vmap(lambda p: jax.random.fold_in(base, p))(jnp.asarray(p_i))

    def one(key, task, demos, rv):
        def g(obs, action, next_obs):
            term = jnp.zeros(obs.shape[:-1])
            return shaped_reward(acfg, rv.params, rv.obs_stats, obs, action, next_obs, term)[1]

        return epic.ground_truth_distance(env, task, demos, g, acfg.ppo.gamma, key)

    out = sharded(jax.vmap(one), 4, mesh)(
        keys, _take(data.test_tasks, p_i), data.run_test_demos(s_i, p_i), rvars
    )
    return np.asarray(_unflat(cfg, len(cfg.shots), out))
