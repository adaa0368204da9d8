"""``MetaConfig``: meta-training and adaptation budgets, and the algorithms' options (static,
a frozen dataclass)."""

from __future__ import annotations

import dataclasses

from metairl_jax.airl import AIRLConfig
from metairl_jax.checks import positive

CONTEXT_SOURCES = ("learned", "airl")


@dataclasses.dataclass(frozen=True)
class MetaConfig:
    """Meta-training and adaptation budgets (the presets: metairl_jax/protocol/presets.py)."""

    airl: AIRLConfig = AIRLConfig()
    meta_iterations: int = 100
    inner_iterations: int = 10
    meta_batch: int = 1
    reward_step: float = 0.5  # α
    policy_step: float = 0.5  # β
    adapt_timesteps: int = 100_000
    eval_every: int = 5  # adaptation iterations between two points of the learning curve
    eval_episodes: int = 8
    meta_airl_policy: str = "task_specific"  # or "random"
    # Meta-AIRL's test-time policy-only phase (reward frozen at the meta-reward), as a fraction
    # of the adaptation iterations. population-irl's finetune freezes half (pol_itr = irl_itr
    # = it // 4: pirl/config/config.py:253-254); on validation tasks half scored decidedly
    # below a quarter, so a quarter (docs/reports/fidelity.md, item 16). 0 adapts both from the
    # start.
    meta_airl_frozen_fraction: float = 0.25
    # Continuous (β = 1) policies: the meta-policy's observation normaliser pools every
    # training task's data (uncapped), instead of being ~the last task's after each
    # meta-iteration; the test-time start reads it (reptile.pool_stats).
    pooled_policy_stats: bool = True
    # Test time only: decay the discriminator's rate linearly to 0 over the adaptation
    # iterations in which the reward learns (after Meta-AIRL's frozen phase); meta-training
    # keeps airl.disc_anneal_iterations. Overrides that field for the adaptation.
    adapt_disc_anneal: bool = False
    # The contextual (GRU, attention) policies' batches are trials: rnn_trials trials of
    # episodes_per_trial episodes each, minibatched over whole trials for back-propagation
    # through time.
    episodes_per_trial: int = 2
    rnn_trials: int = 16
    rnn_minibatches: int = 1  # BPTT cost on the CPU is per minibatch: one scan per epoch
    # A transferred observation normaliser keeps its meta-learned mean/var as a prior worth
    # this many AIRL batches of samples (its count is capped, not interpolated), so the task's
    # own data outweighs it after a few iterations (metairl_jax/reptile.py:transfer_stats).
    transfer_stats_batches: float = 1.0
    # The reward-conditioned algorithms' r̂_{t−1}: "f" (shaped, what the generator optimises)
    # or "g" (the base reward); ``attention_reward`` gives it to Meta-Attention too.
    context_reward: str = "f"
    attention_reward: bool = False
    # Whose reward r̂ is: "learned" (the one being meta-learned and adapted) or "airl" (a
    # separate single-task AIRL run's on the task's demos, then frozen: one per training task
    # before meta-training, one on the k demos before each adaptation). Its budget is
    # ``context_airl_timesteps`` test-task steps (0: ``adapt_timesteps``, AIRL's own budget),
    # counted in the adaptation's env steps.
    context_source: str = "learned"
    context_airl_timesteps: int = 0

    def check(self, recurrent: bool = False, label: str = "meta") -> None:
        """``recurrent``: a GRU algorithm runs (its trials are minibatched whole)."""
        for name in (
            "meta_iterations",
            "inner_iterations",
            "meta_batch",
            "adapt_timesteps",
            "eval_every",
            "eval_episodes",
            "episodes_per_trial",
            "rnn_trials",
        ):
            positive(f"{label}.{name}", getattr(self, name))
        self.airl.check(f"{label}.airl")
        if recurrent and self.rnn_trials % self.rnn_minibatches:
            raise ValueError(
                f"{label}.rnn_trials={self.rnn_trials} is not divisible by {label}."
                f"rnn_minibatches={self.rnn_minibatches} (Meta-RNN minibatches whole trials)"
            )
        for name in ("reward_step", "policy_step"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise ValueError(f"{label}.{name}={v} must be in (0, 1]")
        if self.context_reward not in ("f", "g"):
            raise ValueError(f"{label}.context_reward={self.context_reward!r}: choose f or g")
        if self.context_source not in CONTEXT_SOURCES:
            raise ValueError(
                f"{label}.context_source={self.context_source!r}: choose learned or airl"
            )
        if self.context_airl_timesteps < 0:
            raise ValueError(
                f"{label}.context_airl_timesteps={self.context_airl_timesteps} must be >= 0 "
                "(0: adapt_timesteps)"
            )
        if self.meta_airl_policy not in ("task_specific", "random"):
            raise ValueError(f"{label}.meta_airl_policy must be task_specific or random")
        if not 0.0 <= self.meta_airl_frozen_fraction < 1.0:
            raise ValueError(
                f"{label}.meta_airl_frozen_fraction={self.meta_airl_frozen_fraction} must be "
                "in [0, 1)"
            )
