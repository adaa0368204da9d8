"""The presets: ``quick`` (minutes on a laptop CPU), ``paper`` (the paper's budgets) and
``gpu`` (MuJoCo cut to one lent card's window), one ``ExperimentConfig`` per preset and env.
Where each value comes from (validation tasks or the lineage) is in docs/protocol.md.
"""

from __future__ import annotations

import dataclasses

from metairl_jax.airl import AIRLConfig
from metairl_jax.algorithms import MetaConfig, MetaRNNOptions, RecurrentOptions
from metairl_jax.algorithms.pemirl import PEMIRLOptions
from metairl_jax.checks import ConfigError
from metairl_jax.envs import presets_from
from metairl_jax.expert import ExpertConfig
from metairl_jax.ppo import PPOConfig

from .config import ExperimentConfig

# The quick preset's PPO generator optimises f − log π (the AIRL paper's; its entropy is the
# −log π term, so PPO's bonus is off): on validation tasks it scored decidedly higher for
# Meta-AIRL and PolicyMetaAIRL and level for AIRL and Meta-RNN (docs/protocol.md). On that
# generator 10 epochs pass the rule; 4 recurrent minibatches pass alone but not on top of
# them, and the unclipped value fails more validation runs (docs/protocol.md, "The rule").
_QUICK_META = MetaConfig(
    airl=AIRLConfig(
        generator_reward="f_log_pi",
        ppo=dataclasses.replace(AIRLConfig().ppo, ent_coef=0.0, update_epochs=10),
    ),
    meta_iterations=30,
    inner_iterations=10,
    meta_batch=1,
    reward_step=0.5,
    policy_step=0.5,
    adapt_timesteps=200_000,
    eval_every=10,
    # PEMIRL alone at 4 epochs: decidedly above the shared 10 on validation tasks, on two sets
    # of seeds, where Meta-Attention was decidedly below (docs/algorithms/pemirl.md)
    pemirl=PEMIRLOptions(ppo_epochs=4),
)

# PointMass experts of the paper presets: the batch, rate and minibatches of an expert sweep,
# and the best of 3 restarts per task, so that every task's expert is near its analytic
# optimum (docs/reports/fidelity.md, item 4).
_POINT_MASS_EXPERT = ExpertConfig(
    ppo=PPOConfig(n_envs=128, lr=1e-3, update_epochs=4, num_minibatches=32), restarts=3
)

# PEMIRL under a TRPO generator: no entropy bonus. TRPO scales each step to its KL bound, so
# once the discriminator says little, the quick preset's 0.01 widened the Gaussian without end;
# 0 was chosen on validation tasks (docs/algorithms/pemirl.md, "At the paper preset")
_TRPO_PEMIRL = PEMIRLOptions(entropy_bonus=0.0)

# The paper's budgets (shared/PAPER.md): batch 10,000 timesteps, 10 inner AIRL iterations,
# test-task interaction capped at 1e6 timesteps, 10 demos per training task (100 for MuJoCo).
# The IRL generator is TRPO (the paper's Appendix 8.1) on the reward f, its entropy left out as
# in rllab's TRPO: the AIRL paper's f − log π diverged on PointMass (docs/reports/fidelity.md,
# item 1).
_PAPER_META = MetaConfig(
    airl=AIRLConfig(
        ppo=PPOConfig(n_envs=100, lr=3e-3, update_epochs=4, num_minibatches=20, clip_value=False),
        optimizer="trpo",
    ),
    meta_iterations=100,
    inner_iterations=10,
    meta_batch=1,
    # Reptile step 0.1 for φ and θ (the paper gives none), chosen on validation tasks against
    # 0.5 (docs/protocol.md); Meta-AIRL and Meta-RNN-reward on PointMassFriction chose 0.5
    # (_PAPER_FRICTION_META), and Meta-RNN 0.5 for its φ on both PointMass envs (meta_rnn below).
    reward_step=0.1,
    policy_step=0.1,
    adapt_timesteps=1_000_000,
    eval_every=10,
    recurrent=RecurrentOptions(trials=50, minibatches=5),
    meta_rnn=MetaRNNOptions(reward_step=0.5),
    pemirl=_TRPO_PEMIRL,
)
# Meta-AIRL's and Meta-RNN-reward's own reward step on PointMassFriction, their validation
# choices (Meta-RNN's is 0.5 on both envs, above); every other algorithm there keeps 0.1
_PAPER_FRICTION_META = dataclasses.replace(
    _PAPER_META,
    meta_airl=dataclasses.replace(_PAPER_META.meta_airl, reward_step=0.5),
    meta_rnn_reward=dataclasses.replace(_PAPER_META.meta_rnn_reward, reward_step=0.5),
)

# MuJoCo (MJX) tasks. PPO there scales rewards by 0.1 and does not clip the value (see
# PPOConfig.clip_value): MuJoCo returns are tens, and clipped values stalled the experts.
MJX_ENVS = ("half_cheetah_vel", "ant_vel")


def _mjx_ppo(n_envs: int, minibatches: int, lr: float = 1e-3) -> PPOConfig:
    # clip 0.2 and 10 epochs (SB3's MuJoCo settings), not the paper's clip 0.1: more updates
    # per sample, and a better expert at the same budget (docs/reports/fidelity.md, item 18).
    return PPOConfig(
        n_envs=n_envs,
        lr=lr,
        clip_eps=0.2,
        update_epochs=10,
        num_minibatches=minibatches,
        clip_value=False,
        reward_scale=0.1,
    )


# One expert per task, all tasks' envs on the GPU at once. AntVel (200-step episodes) gets
# twice the envs for half the iterations: the GPU's wall time per iteration is nearly flat in
# the batch at these sizes, so it fits one device call (docs/reports/benchmarks.md).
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
        recurrent=RecurrentOptions(trials=rnn_trials, minibatches=4),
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
    meta = dataclasses.replace(
        meta,
        airl=dataclasses.replace(meta.airl, optimizer="trpo"),
        pemirl=_TRPO_PEMIRL,
        meta_rnn=_PAPER_META.meta_rnn,
    )  # PEMIRL's and Meta-RNN's choices on PointMass, not validated on MuJoCo (docs/protocol.md)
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
            meta=_PAPER_FRICTION_META if env == "point_mass_friction" else _PAPER_META,
            reoptimize_shots=(1, 16),
        )
        for env in ("point_mass", "point_mass_friction")
    },
    "gpu": {},
}
for _name in ("paper", "gpu"):
    for _env in MJX_ENVS:
        PRESETS[_name][_env] = _mjx_presets(_name, _env)


def default_preset(env: str) -> str:
    """The smallest preset ``env`` has: quick on the PointMass envs, gpu on the MuJoCo ones."""
    base = presets_from(env)
    return next((n for n in ("quick", "gpu", "paper") if base in PRESETS[n]), "quick")


def preset(name: str, env: str) -> ExperimentConfig:
    """The preset ``name`` of ``env``; a registered plug-in env gets that of the built-in env
    it names (``metairl_jax.envs.register(..., presets_from=...)``)."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; valid presets: {', '.join(PRESETS)}")
    base = presets_from(env)
    if base not in PRESETS[name]:
        has = [n for n in PRESETS if base in PRESETS[n]]
        raise ConfigError(
            f"preset {name!r} has no config for env {env!r}; it covers: "
            f"{', '.join(PRESETS[name])}; presets of {env!r}: {', '.join(has) or 'none'}"
        )
    cfg = PRESETS[name][base]
    return cfg if base == env else dataclasses.replace(cfg, env=env)
