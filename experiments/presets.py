"""Experiment presets: ``quick`` (minutes on a laptop CPU) and ``paper`` (the paper's budgets).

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

from metairl_jax.airl import AIRLConfig
from metairl_jax.algorithms import MetaConfig
from metairl_jax.algorithms import get as get_algorithm
from metairl_jax.checks import positive
from metairl_jax.envs.models import check_model
from metairl_jax.expert import ExpertConfig
from metairl_jax.ppo import PPOConfig

from .errors import ConfigError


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

    def check(self, algos: tuple[str, ...]) -> None:
        """Raises ``ValueError`` naming the field and the fix; ``algos``: what will run."""
        for name in ("seeds", "n_train_tasks", "train_demos", "chunk"):
            positive(name.replace("n_train_tasks", "tasks"), getattr(self, name))
        if not isinstance(self.adapt_group, int) or self.adapt_group < 0:
            raise ValueError(
                f"adapt_group must be 0 (fit the memory) or a positive integer, got "
                f"{self.adapt_group!r}"
            )
        experts_only = algos == ("expert",)
        if "expert" not in algos:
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
        self.meta.check(recurrent=any(get_algorithm(a).contextual for a in algos if a != "expert"))
        if self.n_val_tasks < 0:
            raise ValueError(f"validation tasks must be >= 0, got {self.n_val_tasks}")
        if self.eval_split not in ("test", "validation"):
            raise ValueError(f"eval_split={self.eval_split!r}: choose test or validation")
        if self.eval_split == "validation" and "expert" not in algos and self.n_val_tasks <= 0:
            raise ValueError("--split validation needs validation tasks (--val-tasks N)")
        if self.demo_policy not in ("stochastic", "deterministic"):
            raise ValueError(
                f"demo_policy={self.demo_policy!r}: choose stochastic or deterministic"
            )
        if self.meta.meta_batch > self.n_train_tasks and not experts_only:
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


# The quick preset's PPO generator optimises f − log π (the AIRL paper's; its entropy is the
# −log π term, so PPO's bonus is off): on validation tasks it scored decidedly higher for
# Meta-AIRL and PolicyMetaAIRL and level for AIRL and Meta-RNN (docs/protocol.md).
_QUICK_META = MetaConfig(
    airl=AIRLConfig(
        generator_reward="f_log_pi", ppo=dataclasses.replace(AIRLConfig().ppo, ent_coef=0.0)
    ),
    meta_iterations=30,
    inner_iterations=10,
    meta_batch=1,
    reward_step=0.5,
    policy_step=0.5,
    adapt_timesteps=200_000,
    eval_every=10,
)

# PointMass experts of the paper presets: 128 envs (12,800 steps a batch), lr 1e-3 and 32
# minibatches: every one of 3 seeds × 8 tasks scores ≥ 0.98 of the analytic optimum on both
# envs (the quick preset's ExpertConfig() reached 0.93–0.95 on Friction's low κ); chosen by
# benchmarks/expert_sweep.py, records in benchmarks/results/gpu/h200_expert_sweep.jsonl.
# One PPO run per task still left 1–4 of the grid's 30 tasks below 0.98 (low κ on Friction,
# 0.947 on PointMass); the best of 3 restarts reached ≥ 0.988 on all 30 of both envs
# (benchmarks/expert_restarts.py on benchmarks/results/gpu/h200_expert_restarts/).
_POINT_MASS_EXPERT = ExpertConfig(
    ppo=PPOConfig(n_envs=128, lr=1e-3, update_epochs=4, num_minibatches=32), restarts=3
)

# The paper's budgets (shared/PAPER.md): batch 10,000 timesteps, 10 inner AIRL iterations,
# test-task interaction capped at 1e6 timesteps, 10 demos per training task (100 for MuJoCo).
# The IRL generator is TRPO (the paper's Appendix 8.1) on the reward f, its entropy left out as
# in rllab's TRPO: the AIRL paper's f − log π diverged on PointMass (docs/fidelity.md, item 1).
_PAPER_META = MetaConfig(
    airl=AIRLConfig(
        ppo=PPOConfig(n_envs=100, lr=3e-3, update_epochs=4, num_minibatches=20, clip_value=False),
        optimizer="trpo",
    ),
    meta_iterations=100,
    inner_iterations=10,
    meta_batch=1,
    # Reptile step 0.1 for φ and θ (the paper gives none), chosen on validation tasks against
    # 0.5 (docs/protocol.md); Meta-AIRL on PointMassFriction chose 0.5 (run with --set).
    reward_step=0.1,
    policy_step=0.1,
    adapt_timesteps=1_000_000,
    eval_every=10,
    rnn_trials=50,
    rnn_minibatches=5,
)

# MuJoCo (MJX) tasks. PPO there scales rewards by 0.1 and does not clip the value (see
# PPOConfig.clip_value): MuJoCo returns are tens, and clipped values stalled the experts.
MJX_ENVS = ("half_cheetah_vel", "ant_vel")


def _mjx_ppo(n_envs: int, minibatches: int, lr: float = 1e-3) -> PPOConfig:
    # clip 0.2 and 10 epochs (SB3's MuJoCo settings) give more updates per sample than the
    # paper's clip 0.1: a CPU HalfCheetahVel expert (v_g 1.5, 16 envs, 480k env steps,
    # zero-action loss 226) ends at loss 98 with clip 0.2, 120 with 0.1 at the same 10 epochs
    # (benchmarks/mjx_expert_cpu.py --clip; docs/fidelity.md, "MuJoCo PPO's clip").
    return PPOConfig(
        n_envs=n_envs,
        lr=lr,
        clip_eps=0.2,
        update_epochs=10,
        num_minibatches=minibatches,
        clip_value=False,
        reward_scale=0.1,
    )


# One expert per task, 128 parallel envs each (13 tasks: 1,664 envs on the GPU at once):
# HalfCheetahVel's 13 experts take 6.2 min on an H100 (benchmarks/results/gpu). AntVel
# (200-step episodes) gets twice the envs for half the iterations: the GPU's wall time per
# iteration is nearly flat in the batch at these sizes, so this fits one device call.
_MJX_EXPERT = ExpertConfig(ppo=_mjx_ppo(128, 8), iterations=250, eval_episodes=16)
_MJX_EXPERT_ENV = {
    "half_cheetah_vel": _MJX_EXPERT,
    "ant_vel": ExpertConfig(ppo=_mjx_ppo(256, 8), iterations=120, eval_episodes=16),
}


def _mjx_meta(n_envs: int, rnn_trials: int, **kw) -> MetaConfig:
    base = dict(
        airl=AIRLConfig(ppo=_mjx_ppo(n_envs, 8), disc_batch=1024, disc_lr=1e-3),
        meta_iterations=10,
        inner_iterations=10,
        meta_batch=4,
        reward_step=0.5,
        policy_step=0.5,
        adapt_timesteps=1_000_000,
        eval_every=10,
        rnn_trials=rnn_trials,
        rnn_minibatches=4,
    )
    return MetaConfig(**{**base, **kw})


def _mjx_presets(name: str, env: str) -> ExperimentConfig:
    """``gpu``: thousands of parallel envs per call on one GPU (measured on an H100: its 13
    experts alone take 6.2 min, so split the algorithms over calls with ``--algo a,b``);
    ``paper``: the paper's budgets (100 demos per training task, batch
    ≈10,000 timesteps, 100 meta-iterations, 1e6 test-task timesteps, k ∈ {1, 10, 100})."""
    common = dict(
        env=env,
        preset=name,
        n_train_tasks=10,
        n_test_tasks=3,
        shots=(1, 10, 100),
        expert=_MJX_EXPERT_ENV[env],
        reoptimize_shots=(1, 100),  # the paper's Table 1 is Ant 100-shot
        # Table 1's planner at the paper's clip 0.1 (its Appendix: "a PPO planner with an
        # entropy coefficient of 0.01 and a clip range of 0.1"); the experts keep 0.2 (above)
        reopt=dataclasses.replace(
            _MJX_EXPERT,
            iterations=100,
            ppo=dataclasses.replace(_MJX_EXPERT.ppo, clip_eps=0.1, ent_coef=0.01),
        ),
    )
    if name == "gpu":
        # Sized for one ≤ 10-minute device call per env with the four algorithms as four
        # processes on one GPU: batch Reptile over all 10 training tasks (5 seeds × 10 tasks ×
        # 128 envs = 6,400 envs in meta-training; the GPU's wall time per iteration is nearly
        # flat in the batch, so a wide meta-batch is cheaper than more meta-iterations) and
        # 20 AIRL iterations per test run (5 seeds × 3 test tasks × 3 k × 128 envs = 5,760
        # envs in adaptation): 128 envs × 150 (HalfCheetahVel) or 200 (AntVel) steps × 20.
        meta = _mjx_meta(
            128,
            64,
            meta_iterations=4,
            meta_batch=10,
            adapt_timesteps={"half_cheetah_vel": 384_000, "ant_vel": 512_000}[env],
            eval_every=10,
        )
        # chunk 1: a checkpoint (and a progress line) after every meta-iteration, so a run cut
        # by the end of a device call resumes where it was (benchmarks/gpu_grid.py)
        return ExperimentConfig(**common, train_demos=20, meta=meta, reoptimize=False, chunk=1)
    # ≈ 10,000 timesteps per batch (64 × 150 = 9,600; 50 × 200 = 10,000), divisible into 8
    # minibatches; Meta-RNN's trials are 2 episodes.
    n_envs, trials = {"half_cheetah_vel": (64, 32), "ant_vel": (50, 24)}[env]
    common.update(n_train_tasks=20, n_test_tasks=5, n_val_tasks=5)
    meta = _mjx_meta(
        n_envs, trials, meta_iterations=100, meta_batch=1, reward_step=0.1, policy_step=0.1
    )  # meta-batch 1: the PointMass paper preset's Reptile step
    meta = dataclasses.replace(meta, airl=dataclasses.replace(meta.airl, optimizer="trpo"))
    return ExperimentConfig(**common, train_demos=100, meta=meta)


PRESETS: dict[str, dict[str, ExperimentConfig]] = {
    "quick": {
        "point_mass": ExperimentConfig(env="point_mass", preset="quick", meta=_QUICK_META),
        "point_mass_friction": ExperimentConfig(
            env="point_mass_friction", preset="quick", meta=_QUICK_META
        ),
    },
    "paper": {
        env: ExperimentConfig(
            env=env,
            preset="paper",
            n_train_tasks=20,
            n_test_tasks=5,
            n_val_tasks=5,
            shots=(1, 2, 4, 8, 16),
            expert=_POINT_MASS_EXPERT,
            meta=_PAPER_META,
            reoptimize_shots=(1, 16),
        )
        for env in ("point_mass", "point_mass_friction")
    },
    "gpu": {},
}
for _name in ("paper", "gpu"):
    for _env in MJX_ENVS:
        PRESETS[_name][_env] = _mjx_presets(_name, _env)


def preset(name: str, env: str) -> ExperimentConfig:
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; valid presets: {', '.join(PRESETS)}")
    if env not in PRESETS[name]:
        raise ConfigError(
            f"preset {name!r} has no config for env {env!r}; it covers: {', '.join(PRESETS[name])}"
        )
    return PRESETS[name][env]


def _coerce(value: str, annotation: Any, current: Any) -> Any:
    try:
        parsed = ast.literal_eval(value)
    except (ValueError, SyntaxError):
        parsed = value  # bare strings
    if isinstance(current, bool):
        if value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise ConfigError(f"expected true or false, got {value!r}")
    if isinstance(current, int) and not isinstance(current, bool):
        if not isinstance(parsed, int) or isinstance(parsed, bool):
            raise ConfigError(f"expected an integer, got {value!r}")
        return parsed
    if isinstance(current, float):
        if not isinstance(parsed, int | float) or isinstance(parsed, bool):
            raise ConfigError(f"expected a number, got {value!r}")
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


def override(cfg, dotted: str, value: str):
    """``cfg`` with the (possibly nested) field ``dotted`` set from the string ``value``."""
    head, _, rest = dotted.partition(".")
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    if head not in fields:
        raise ConfigError(
            f"unknown config field {dotted!r} in {type(cfg).__name__}; fields: {', '.join(fields)}"
        )
    current = getattr(cfg, head)
    if rest:
        if not dataclasses.is_dataclass(current):
            raise ConfigError(f"config field {head!r} has no sub-fields (got {dotted!r})")
        return dataclasses.replace(cfg, **{head: override(current, rest, value)})
    if dataclasses.is_dataclass(current):
        raise ConfigError(f"config field {dotted!r} is a group; set one of its fields")
    hints = typing.get_type_hints(type(cfg))
    try:
        new = _coerce(value, hints.get(head), current)
    except ConfigError as e:
        raise ConfigError(f"--set {dotted}={value}: {e}") from None
    return dataclasses.replace(cfg, **{head: new})


def apply_sets(cfg, items) -> ExperimentConfig:
    """``cfg`` with every ``--set FIELD=VALUE`` of ``items`` applied, in order."""
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set takes FIELD=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        cfg = override(cfg, k.strip(), v.strip())
    return cfg


def to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def flat_fields(d: dict, prefix: str = "") -> dict:
    """A nested config dict (``to_dict``) as ``{dotted field: value}``: the names ``--set``
    takes."""
    out = {}
    for k, v in d.items():
        out.update(flat_fields(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
    return out


def to_json(cfg) -> str:
    return json.dumps(to_dict(cfg), indent=1, sort_keys=True)


def _rebuild(cls, data: dict):
    hints = typing.get_type_hints(cls)
    kw = {}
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


def _legacy(data: dict) -> dict:
    """Stored configs of earlier versions in today's fields, as they ran: ``meta.airl.
    entropy_in_reward`` became ``generator_reward`` ("f_log_pi" when true); a config without
    ``seed_demos`` or ``meta.pooled_policy_stats`` ran before they existed (shared demos, the
    last task's normaliser)."""
    if "meta" not in data:
        return data
    meta = dict(data["meta"])
    airl = dict(meta.get("airl", {}))
    if "entropy_in_reward" in airl and "generator_reward" not in airl:
        airl["generator_reward"] = "f_log_pi" if airl["entropy_in_reward"] else "f"
    meta["airl"] = airl
    meta.setdefault("pooled_policy_stats", False)
    return {**data, "meta": meta, "seed_demos": data.get("seed_demos", False)}


def from_dict(data: dict) -> ExperimentConfig:
    return _rebuild(ExperimentConfig, _legacy(data))
