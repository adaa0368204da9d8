"""``ExperimentConfig``: everything one run of the protocol needs besides the algorithms and
the output folder, and its text forms.

Every field of ``ExperimentConfig`` (nested ones with dots) can be overridden from the CLI with
``--set meta.inner_iterations=5 --set expert.iterations=200`` and the resolved config is written
to ``config.json`` in the run folder.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import typing
from typing import Any

from metairl_jax.algorithms import MetaConfig
from metairl_jax.checks import ConfigError, positive
from metairl_jax.envs.models import check_model
from metairl_jax.expert import ExpertConfig


@dataclasses.dataclass(frozen=True)
class ExperimentConfig:
    """Everything one run needs besides the algorithm names and the output folder.

    Task sets and demonstrations come from ``data_seed`` (shared by every algorithm and seed,
    so comparisons are on identical data); ``seeds`` learning seeds are a vmapped axis.
    """

    env: str = "point_mass"
    preset: str = "quick"
    n_train_tasks: int = 10
    n_test_tasks: int = 3
    # Validation tasks, from their own data stream: every hyperparameter is chosen by runs on
    # them (``eval_split="validation"``), and reported numbers come from test tasks that no
    # choice has seen (docs/protocol.md).
    n_val_tasks: int = 0
    eval_split: str = "test"  # or "validation": adapt on the validation tasks instead
    train_demos: int = 10
    shots: tuple[int, ...] = (1, 2, 4, 8)
    seeds: int = 5
    first_seed: int = 0  # learning seeds are first_seed .. first_seed + seeds − 1
    data_seed: int = 0
    friction_range: tuple[float, float] | None = None  # PointMassFriction only
    # MuJoCo envs: a named model of envs.mjx_vel.MODELS ("" is the env's DEFAULT_MODEL)
    env_model: str = ""
    # Demos are sampled from the stochastic expert (the paper's lineage: inverse_rl and
    # population-irl sample their experts), so k demos are k samples of its behaviour;
    # "deterministic" rolls out the mean action instead. Recorded in the demo metadata.
    demo_policy: str = "stochastic"
    # Every learning seed draws its own demos from the experts (the tasks stay shared), so the
    # spread over seeds covers the demos too; seed 0's are the shared set of demos.npz. False:
    # every seed on the one set. Needs experts (a --demos file has one set only).
    seed_demos: bool = True
    expert: ExpertConfig = ExpertConfig()
    meta: MetaConfig = MetaConfig()
    reoptimize: bool = True
    reoptimize_shots: tuple[int, ...] = (1,)  # Table 1 runs a fresh PPO on these k's rewards
    reopt: ExpertConfig = ExpertConfig(iterations=150)
    chunk: int = 5  # meta-iterations per jitted call (progress and checkpoint granularity)
    # Adaptation runs vmapped at once per device (0: as many as 40 % of its memory holds),
    # for memory only: the results are the same to float32 rounding (tests/experiments).
    adapt_group: int = 0

    @property
    def test_demos(self) -> int:
        return max(self.shots)

    @property
    def demos_per_task(self) -> int:
        return max(self.train_demos, self.test_demos)

    @property
    def n_tasks(self) -> int:
        return self.n_train_tasks + self.n_test_tasks + self.n_val_tasks

    @property
    def n_eval_tasks(self) -> int:
        """The tasks the k-shot adaptation runs on: the test or the validation tasks."""
        return self.n_val_tasks if self.eval_split == "validation" else self.n_test_tasks

    def check(self, specs: tuple = ()) -> None:
        """Raises ``ValueError`` naming the field and the fix; ``specs``: the algorithms that
        will run (``AlgorithmSpec``s; none: experts only)."""
        for name in ("seeds", "n_train_tasks", "train_demos", "chunk"):
            positive(name.replace("n_train_tasks", "tasks"), getattr(self, name))
        if not isinstance(self.adapt_group, int) or self.adapt_group < 0:
            raise ValueError(
                f"adapt_group must be 0 (fit the memory) or a positive integer, got "
                f"{self.adapt_group!r}"
            )
        if specs:
            positive("test tasks", self.n_test_tasks)
        if not self.shots or any((not isinstance(k, int)) or k <= 0 for k in self.shots):
            raise ValueError(f"shots must be positive integers, got {self.shots!r}")
        if self.friction_range is not None:
            lo, hi = self.friction_range
            if not (0 < lo <= hi <= 1):
                raise ValueError(
                    f"friction range ({lo}, {hi}) must satisfy 0 < low <= high <= 1, e.g. 0.1,1"
                )
        if self.env_model:
            check_model(self.env, self.env_model)
        self.expert.check("expert")
        self.reopt.check("reopt")
        self.meta.check(recurrent=any(s.contextual for s in specs))
        for spec in specs:
            self.meta.check_options(spec)
        if self.n_val_tasks < 0:
            raise ValueError(f"validation tasks must be >= 0, got {self.n_val_tasks}")
        if self.eval_split not in ("test", "validation"):
            raise ValueError(f"eval_split={self.eval_split!r}: choose test or validation")
        if self.eval_split == "validation" and specs and self.n_val_tasks <= 0:
            raise ValueError("--split validation needs validation tasks (--val-tasks N)")
        if self.demo_policy not in ("stochastic", "deterministic"):
            raise ValueError(
                f"demo_policy={self.demo_policy!r}: choose stochastic or deterministic"
            )
        if self.meta.meta_batch > self.n_train_tasks and specs:
            raise ValueError(
                f"meta.meta_batch={self.meta.meta_batch} exceeds the {self.n_train_tasks} "
                "training tasks"
            )
        if self.reoptimize and any(k not in self.shots for k in self.reoptimize_shots):
            raise ValueError(
                f"reoptimize_shots {self.reoptimize_shots} must be a subset of shots {self.shots}"
            )

    @property
    def eval_start(self) -> int:
        """Index of the first adaptation task in the run's task list (train, test, val)."""
        n = self.n_train_tasks
        return n + self.n_test_tasks if self.eval_split == "validation" else n


def _coerce(value: str, annotation: Any, current: Any) -> Any:
    try:
        parsed = ast.literal_eval(value)
    except (ValueError, SyntaxError):
        parsed = value  # bare strings
    optional = "None" in str(annotation)
    if optional and value.strip().lower() in ("none", "null"):  # an optional field's unset
        return None
    alt = " or None" if optional else ""
    if isinstance(current, bool):
        if value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise ConfigError(f"expected true or false{alt}, got {value!r}")
    if isinstance(current, int) and not isinstance(current, bool):
        if not isinstance(parsed, int) or isinstance(parsed, bool):
            raise ConfigError(f"expected an integer{alt}, got {value!r}")
        return parsed
    if isinstance(current, float):
        if not isinstance(parsed, int | float) or isinstance(parsed, bool):
            raise ConfigError(f"expected a number{alt}, got {value!r}")
        return float(parsed)
    if isinstance(current, tuple) or (current is None and "tuple" in str(annotation)):
        if isinstance(parsed, int | float):
            parsed = (parsed,)
        if not isinstance(parsed, tuple | list):
            raise ConfigError(f"expected a tuple like (1, 2), got {value!r}")
        return tuple(parsed)
    if isinstance(current, str):
        return str(parsed)
    return parsed


def override(cfg, dotted: str, value: str, *, full: str = ""):
    """``cfg`` with the (possibly nested) field ``dotted`` set from the string ``value``
    (``full``: the whole dotted name, for the error of a nested field)."""
    full = full or dotted
    head, _, rest = dotted.partition(".")
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    plugins = {}
    if isinstance(cfg, MetaConfig):  # set through meta.NAME.FIELD, not as a whole
        fields.pop("extensions")
        plugins = _plugin_groups()
    if head not in fields and head in plugins:
        spec = plugins[head]
        if not rest:
            raise ConfigError(f"config field {full!r} is a group; set one of its fields")
        return cfg.with_options(spec, override(cfg.options(spec), rest, value, full=full))
    if head not in fields:
        groups = ", ".join(plugins)
        raise ConfigError(
            f"unknown config field {dotted!r} in {type(cfg).__name__}; fields: {', '.join(fields)}"
            + (f"; plug-in groups: {groups}" if groups else "")
        )
    current = getattr(cfg, head)
    if rest:
        if not dataclasses.is_dataclass(current):
            raise ConfigError(f"config field {head!r} has no sub-fields (got {dotted!r})")
        return dataclasses.replace(cfg, **{head: override(current, rest, value, full=full)})
    if dataclasses.is_dataclass(current):
        raise ConfigError(f"config field {dotted!r} is a group; set one of its fields")
    hints = typing.get_type_hints(type(cfg))
    try:
        new = _coerce(value, hints.get(head), current)
    except ConfigError as e:
        raise ConfigError(f"--set {full}={value}: {e}") from None
    return dataclasses.replace(cfg, **{head: new})


def apply_sets(cfg, items) -> ExperimentConfig:
    """``cfg`` with every ``--set FIELD=VALUE`` of ``items`` applied, in order."""
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set takes FIELD=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        cfg = override(cfg, RENAMED.get(k.strip(), k.strip()), v.strip())
    return cfg


def _plugin_groups() -> dict:
    """The registered algorithms with an option group of their own (``AlgorithmSpec.options``),
    by name: ``meta.NAME`` beside the built-in groups."""
    from metairl_jax.algorithms import ALGORITHMS

    return {n: s for n, s in ALGORITHMS.items() if s.options is not None}


def to_dict(cfg) -> dict:
    """``cfg`` as nested dicts; a plug-in's group (``MetaConfig.extensions``) sits under
    ``meta`` beside the built-in ones, under the name ``--set`` gives it."""
    d = dataclasses.asdict(cfg)
    meta = d.get("meta", d if isinstance(cfg, MetaConfig) else None)
    if isinstance(meta, dict) and "extensions" in meta:
        for name, items in meta.pop("extensions"):
            meta[name] = {k: v for k, v in items}
    return d


def flat_fields(d: dict, prefix: str = "") -> dict:
    """A nested config dict (``to_dict``) as ``{dotted field: value}``: the names ``--set``
    takes."""
    out = {}
    for k, v in d.items():
        out.update(flat_fields(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
    return out


def to_json(cfg) -> str:
    return json.dumps(to_dict(cfg), indent=1, sort_keys=True)


def _frozen(v):
    """A JSON value as a hashable config value (lists → tuples)."""
    return tuple(_frozen(x) for x in v) if isinstance(v, list | tuple) else v


def _rebuild(cls, data: dict):
    hints = typing.get_type_hints(cls)
    kw = {}
    if cls is MetaConfig:  # groups that are no field: plug-ins' (to_dict)
        names = {f.name for f in dataclasses.fields(cls)}
        extra = {k: v for k, v in data.items() if k not in names and isinstance(v, dict)}
        kw["extensions"] = tuple(
            (k, tuple((f, _frozen(x)) for f, x in v.items())) for k, v in sorted(extra.items())
        )
        data = {k: v for k, v in data.items() if k != "extensions"}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        v = data[f.name]
        t = hints[f.name]
        if dataclasses.is_dataclass(t):
            v = _rebuild(t, v)
        elif isinstance(v, list):
            v = tuple(v)
        kw[f.name] = v
    return cls(**kw)


# Fields that moved into an algorithm's option group (``meta.X`` → ``meta.GROUP.FIELD``). Stored
# configs and ``--set`` both still take the old names, so recorded commands rerun as written.
RENAMED = {
    "meta.meta_airl_policy": "meta.meta_airl.policy",
    "meta.meta_airl_frozen_fraction": "meta.meta_airl.frozen_fraction",
    "meta.episodes_per_trial": "meta.recurrent.episodes_per_trial",
    "meta.rnn_trials": "meta.recurrent.trials",
    "meta.rnn_minibatches": "meta.recurrent.minibatches",
    "meta.pooled_policy_stats": "meta.recurrent.pooled_stats",
    "meta.context_reward": "meta.context.reward",
    "meta.context_source": "meta.context.source",
    "meta.context_airl_timesteps": "meta.context.airl_timesteps",
    "meta.attention_reward": "meta.meta_attention.reads_reward",
}


def _legacy(data: dict) -> dict:
    """Stored configs of earlier versions in today's fields, as they ran: the ``RENAMED``
    fields moved; ``meta.airl.entropy_in_reward`` became ``generator_reward`` ("f_log_pi"
    when true); a config without ``seed_demos`` or the pooled normaliser ran before they
    existed (shared demos, the last task's normaliser)."""
    if "meta" not in data:
        return data
    meta = {k: dict(v) if isinstance(v, dict) else v for k, v in data["meta"].items()}
    airl = meta.setdefault("airl", {})
    if "entropy_in_reward" in airl and "generator_reward" not in airl:
        airl["generator_reward"] = "f_log_pi" if airl["entropy_in_reward"] else "f"
    if "recurrent" not in meta and "pooled_policy_stats" not in meta:
        meta["pooled_policy_stats"] = False
    for old, new in RENAMED.items():
        name = old.split(".")[1]
        if name in meta:
            group, field = new.split(".")[1:]
            meta.setdefault(group, {}).setdefault(field, meta.pop(name))
    return {**data, "meta": meta, "seed_demos": data.get("seed_demos", False)}


def from_dict(data: dict) -> ExperimentConfig:
    """The config of ``to_dict``'s form. Raises ``ConfigError`` for a dict with none of its
    fields (a run folder's config.json holds it under ``"config"``), which would otherwise
    come back as the default config."""
    names = {f.name for f in dataclasses.fields(ExperimentConfig)}
    if not isinstance(data, dict) or not names & set(data):
        keys = ", ".join(sorted(data)) if isinstance(data, dict) else type(data).__name__
        raise ConfigError(f"not an ExperimentConfig dict (it has: {keys}); a run folder's "
                          "config.json holds one under 'config'")  # fmt: skip
    return _rebuild(ExperimentConfig, _legacy(data))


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
