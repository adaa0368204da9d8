"""The whole protocol in one call, for a script or a notebook: experts, their demos, then per
algorithm meta-training over seeds, the seeds × tasks × k adaptation, Table 1's
reoptimisation and EPIC. ``experiments/`` runs the same functions with run folders,
checkpoints and reports around them.

    result = run_grid(preset("quick", "point_mass"), (get_algorithm("airl"),))
    result.scores("airl")      # [seeds, tasks, k]: normalised score of the final policies
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from metairl_jax.algorithms import AlgorithmSpec, make_budget
from metairl_jax.checks import ConfigError
from metairl_jax.evaluate import normalized_score

from .adapt import adapt_all, epic_all, reoptimize_all, reoptimize_ground_truth
from .config import ExperimentConfig, check_budget_divisible
from .data import Data, build_env, data_key, sample_all_tasks, take
from .experts import draw_demos, train_best_experts
from .meta import meta_train_all


@dataclasses.dataclass
class GridResult:
    """``run_grid``'s arrays (host numpy), per algorithm name."""

    data: Data
    expert_loss: np.ndarray  # [n_tasks]: the experts' ground-truth loss, every task
    adapt: dict[str, dict]  # adapt_all's results, leaves [seeds, tasks, k, ...]
    reopt: dict[str, np.ndarray | None]  # [seeds, tasks, reoptimize_shots]
    epic: dict[str, np.ndarray | None]  # [seeds, tasks, k]; None without a reward model
    reopt_ground_truth: np.ndarray | None  # [seeds, tasks]: PPO on the true reward

    def scores(self, name: str) -> np.ndarray:
        """Normalised score (0 the zero action, 1 the reference) of every final loss."""
        zero, ref = self.data.test_reference()
        loss = self.adapt[name]["loss"]
        return np.asarray(normalized_score(loss, zero[:, None], ref[:, None]))


def check_run(cfg: ExperimentConfig, specs: tuple[AlgorithmSpec, ...], env) -> None:
    """Everything ``run_grid`` would find wrong, before it compiles: the configs' fields, the
    PPO minibatches, each algorithm's adaptation budget. Raises ``ConfigError``."""
    try:
        cfg.check(specs)
        for spec in specs:
            make_budget(spec, cfg.meta, env).check(f"{spec.name} on {cfg.env}")
    except ConfigError:
        raise
    except ValueError as e:
        raise ConfigError(str(e)) from None
    check_budget_divisible(cfg, env)


def run_grid(
    cfg: ExperimentConfig,
    specs: tuple[AlgorithmSpec, ...],
    env=None,
    mesh=None,
    log=None,
    experts: tuple | None = None,
) -> GridResult:
    """Runs the protocol of ``cfg`` for ``specs`` (``env``: ``build_env(cfg)`` by default;
    ``experts``: ``(policy_vars [n_tasks], losses [n_tasks])`` instead of training them;
    ``log(message)`` between stages). Nothing is written to disk."""
    env = build_env(cfg) if env is None else env
    check_run(cfg, tuple(specs), env)
    say = log or (lambda _: None)
    tasks = sample_all_tasks(cfg, env)
    if experts is None:
        say(f"training {cfg.n_tasks} experts")
        states, final, _, _ = train_best_experts(cfg, env, tasks, data_key(cfg, 1)[None], mesh=mesh)
        experts = take(states, 0).policy, final[0]
    policy_vars, expert_loss = experts
    data, _ = draw_demos(cfg, env, tasks, policy_vars, expert_loss, mesh)
    result = GridResult(data, np.asarray(expert_loss), {}, {}, {}, None)
    if cfg.reoptimize and cfg.reoptimize_shots and specs:
        result.reopt_ground_truth = reoptimize_ground_truth(cfg, env, data, mesh)
    for spec in specs:
        say(f"{spec.name}: meta-training {cfg.seeds} seeds")
        ms, _ = meta_train_all(spec, cfg, env, data, mesh=mesh)
        say(f"{spec.name}: adapting {cfg.seeds} seeds × {cfg.n_eval_tasks} tasks × {cfg.shots}")
        states, res = adapt_all(spec, cfg, env, data, ms, mesh=mesh)
        result.adapt[spec.name] = jax.tree.map(np.asarray, res)
        result.reopt[spec.name] = (
            reoptimize_all(spec, cfg, env, data, states, mesh)
            if cfg.reoptimize and cfg.reoptimize_shots
            else None
        )
        result.epic[spec.name] = epic_all(spec, cfg, env, data, states, mesh)
    return result
