"""The paper's experimental protocol as library functions, batched over seeds × tasks × k.

    cfg = preset("quick", "point_mass")                 # or ExperimentConfig(...)
    env = build_env(cfg)
    tasks = sample_all_tasks(cfg, env)                  # train | test | validation
    states, loss, _, _ = train_best_experts(cfg, env, tasks, data_key(cfg, 1)[None])
    data, draw = draw_demos(cfg, env, tasks, take(states, 0).policy, loss[0])
    ms, _ = meta_train_all(spec, cfg, env, data)        # every seed, vmapped
    airl_states, results = adapt_all(spec, cfg, env, data, ms)   # [seeds, tasks, k]
    reopt = reoptimize_all(spec, cfg, env, data, airl_states)    # Table 1
    epic = epic_all(spec, cfg, env, data, airl_states)

Each long step takes a ``progress`` callback and an optional ``ckpt_dir`` (a resumed step ends
as an uninterrupted one would), as brax's ``train`` does. Run folders, file formats and the
CLI's error texts stay in ``experiments/``; ``metairl_jax.protocol.run_grid`` is the whole
chain in one call.
"""

from metairl_jax.checks import ConfigError

from .adapt import adapt_all, adapt_keys, epic_all, reoptimize_all, reoptimize_ground_truth
from .config import (
    RENAMED,
    ExperimentConfig,
    apply_sets,
    check_budget_divisible,
    flat_fields,
    from_dict,
    override,
    to_dict,
)
from .data import (
    Data,
    build_env,
    data_key,
    demo_keys,
    env_model,
    grid_index,
    sample_all_tasks,
    seed_keys,
    split_data,
    take,
)
from .experts import (
    DemoDraw,
    demo_meta,
    draw_demos,
    expert_demos,
    expert_quality,
    reference_losses,
    seed_expert_demos,
    train_best_experts,
    train_experts,
)
from .grid import GridResult, check_run, run_grid
from .meta import MetaTrainer, fit_contexts, meta_chunks, meta_train_all
from .presets import PRESETS, default_preset, preset
from .stage import Stage, Stop, has_checkpoint

__all__ = [
    "RENAMED",
    "run_grid",
    "check_run",
    "GridResult",
    "draw_demos",
    "DemoDraw",
    "check_budget_divisible",
    "has_checkpoint",
    "meta_train_all",
    "meta_chunks",
    "env_model",
    "build_env",
    "ConfigError",
    "PRESETS",
    "Data",
    "ExperimentConfig",
    "MetaTrainer",
    "Stage",
    "Stop",
    "adapt_all",
    "adapt_keys",
    "apply_sets",
    "data_key",
    "demo_keys",
    "demo_meta",
    "epic_all",
    "expert_demos",
    "expert_quality",
    "fit_contexts",
    "flat_fields",
    "from_dict",
    "grid_index",
    "override",
    "default_preset",
    "preset",
    "reference_losses",
    "reoptimize_all",
    "reoptimize_ground_truth",
    "sample_all_tasks",
    "seed_expert_demos",
    "seed_keys",
    "split_data",
    "take",
    "to_dict",
    "train_best_experts",
    "train_experts",
]
