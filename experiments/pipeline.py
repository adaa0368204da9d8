"""The run folder's side of the protocol (``metairl_jax.protocol`` holds the science): the
environment from a config, the checks whose messages name CLI flags, experts and demos on
disk, and where a run folder keeps each stage's checkpoints."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import numpy as np

from metairl_jax import algorithms, protocol
from metairl_jax.checkpoint import Checkpointer, CheckpointError
from metairl_jax.checks import ConfigError
from metairl_jax.demos import load_demos, save_demos, tasks_from_meta
from metairl_jax.expert import make_expert
from metairl_jax.fileio import atomic_write_json
from metairl_jax.protocol import (
    Data,
    ExperimentConfig,
    data_key,
    draw_demos,
    expert_quality,
    flat_fields,
    sample_all_tasks,
    split_data,
    take,
    to_dict,
    train_best_experts,
)


def algo_choices() -> tuple[str, ...]:
    """What ``--algo`` takes: the registry's names (a plug-in's too), ``expert``, ``all`` and
    ``extended``."""
    return ("expert", *algorithms.names(), "all", "extended")


def specs_of(algos: tuple[str, ...]) -> tuple[algorithms.AlgorithmSpec, ...]:
    """The registry's specs of ``--algo``'s names; ``expert`` (experts only) is none."""
    return tuple(algorithms.get(a) for a in algos if a != "expert")


def with_option_groups(cfg: ExperimentConfig, algos) -> ExperimentConfig:
    """``cfg`` with the plug-in option groups of ``algos`` written out (``MetaConfig``)."""
    return dataclasses.replace(cfg, meta=cfg.meta.with_groups_of(specs_of(algos)))


def validate(cfg: ExperimentConfig, algos: tuple[str, ...]) -> None:
    """Checks the config before anything is compiled (``ExperimentConfig.check`` and the
    configs inside it); raises ``ConfigError`` naming the fix."""
    try:
        cfg.check(specs_of(algos))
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
    "meta.meta_airl.frozen_fraction",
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


def check_adaptation_budget(cfg: ExperimentConfig, env, algos: tuple[str, ...]) -> list[str]:
    """``protocol.check_run``'s checks against the env (each algorithm's test-time AIRL fits at
    least one evaluation block of ``eval_every`` iterations into ``meta.adapt_timesteps``; the
    PPO minibatches split their batch), found before meta-training, not after it. Returns a
    note for each algorithm whose budget is rounded down to whole blocks (the run logs them),
    since the steps beyond the last whole block are not used."""
    specs = specs_of(algos)
    protocol.check_run(cfg, specs, env)
    notes = [algorithms.make_budget(s, cfg.meta, env).rounding_note(s.name) for s in specs]
    return [n for n in notes if n]


def check_context_settings(cfg: ExperimentConfig, algos: tuple[str, ...]) -> list[str]:
    """A note (the run logs it) for each algorithm of the run that reads no r̂ while an r̂
    setting (``meta.context.*``) is changed from its default: it ignores them, as an
    ``--algo extended`` run needs."""
    m, default = cfg.meta, algorithms.ContextOptions()
    changed = [
        f"meta.context.{f.name}={getattr(m.context, f.name)}"
        for f in dataclasses.fields(default)
        if getattr(m.context, f.name) != getattr(default, f.name)
    ]
    if not changed:
        return []
    ignore = [
        s.name for s in specs_of(algos) if algorithms.airl_config_for(s, m).context_reward == "none"
    ]
    if not ignore:
        return []
    return [
        f"{', '.join(changed)}: ignored by {', '.join(ignore)} (no r̂ input; it applies to "
        "meta_rnn_reward, and to meta_attention with meta.meta_attention.reads_reward=true)"
    ]


def expert_ckpt(out: Path) -> Path:
    """Where a run folder's expert training keeps its per-chunk checkpoints."""
    return Path(out) / "checkpoints" / "experts_training"


EXPERTS_VERSION = 1


def _experts_identity(cfg: ExperimentConfig) -> dict:
    """What must match for stored experts to stand in for training them again."""
    return {
        "env": cfg.env,
        "data_seed": cfg.data_seed,
        "n_train_tasks": cfg.n_train_tasks,
        "n_tasks": cfg.n_tasks,
        "friction_range": list(cfg.friction_range) if cfg.friction_range else None,
        # experts of another MuJoCo model (brax's cheetah, the feet-only Ant) do not stand in
        "env_model": protocol.env_model(cfg),
        "expert": to_dict(cfg.expert),
    }


def save_experts(
    out: Path, cfg: ExperimentConfig, policy_vars, expert_loss, restart_losses=None
) -> None:
    """One expert per task (``policy_vars`` leaves ``[n_tasks, ...]``): an orbax checkpoint in
    ``out/experts`` plus ``out/experts.json`` (the config they came from and their losses), so
    ``--experts out`` rolls out demos again without training."""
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
    *,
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
            cfg, env, tasks, keys, progress=progress, mesh=mesh, ckpt_dir=expert_ckpt(out)
        )
        policy_vars, expert_loss = take(states, 0).policy, final[0]
        save_experts(out, cfg, policy_vars, expert_loss, tries[0])
    else:
        policy_vars, expert_loss = experts
    data, draw = draw_demos(cfg, env, tasks, policy_vars, expert_loss, mesh)
    save_demos(out / "demos", draw.shared, draw.meta)
    zero, ref = (np.asarray(draw.meta[k]) for k in ("zero_action_loss", "reference_loss"))
    quality = expert_quality(env, expert_loss, zero, ref)
    log(f"experts: {quality}, demos saved to {out / 'demos.npz'}")
    if draw.per_seed is not None:
        for i, seed in enumerate(range(cfg.first_seed, cfg.first_seed + cfg.seeds)):
            if seed:  # seed 0's are demos.npz
                save_demos(out / f"demos_seed{seed}", take(draw.per_seed, i), draw.meta)
        log(f"each of the {cfg.seeds} seeds draws its own demos from the experts (demos_seedS.npz)")
    return data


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


def budget(spec, cfg: ExperimentConfig, env) -> algorithms.Budget:
    """The algorithm's env steps under this run's config, its training tasks' separate AIRL
    runs counted."""
    return algorithms.make_budget(spec, cfg.meta, env, cfg.n_train_tasks)


def context_ckpt(out: Path, algo: str, part: str) -> Path:
    """Where a run folder keeps ``algo``'s separate single-task AIRL runs for r̂ (``part``:
    ``train`` before meta-training, ``adapt`` before the adaptation)."""
    return Path(out) / "checkpoints" / f"{algo}_context_{part}"


def adapt_ckpt(out: Path, algo: str) -> Path:
    """Where a run folder keeps ``algo``'s checkpoint of the k-shot adaptation."""
    return Path(out) / "checkpoints" / f"{algo}_adapt"


def reopt_ckpt(out: Path, algo: str) -> Path:
    """Where a run folder keeps ``algo``'s checkpoint of Table 1's reoptimisation (``algo``
    ``ground_truth``: its row of fresh PPO on the true reward)."""
    return Path(out) / "checkpoints" / f"{algo}_reopt"
