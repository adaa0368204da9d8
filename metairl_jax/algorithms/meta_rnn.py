"""Meta-RNN (the paper's Algorithm 2): an RL²-style GRU policy on (s_t, a_{t−1}, d_{t−1}),
its hidden state carried across the episodes of a trial.

    meta-iteration, task i drawn:
        θ_i ← θ                                φ_i ← φ_G
        (θ_i, φ_i) ← M AIRL iterations on task i, on trials of several episodes
        θ ← θ_i  (β = 1: θ trained continuously across tasks)
        φ_G ← φ_G + α (φ_i − φ_G)
    adaptation:
        θ ← θ                                  φ ← φ_G
        zero-shot: θ fixed, the loss of a trial's last episode (RL²'s reading);
        fine-tuned: AIRL on both for the interaction cap

The GRU's observation normaliser pools every training task's data
(``RecurrentOptions.pooled_stats``), so the test-time start does not read the last task's
statistics alone. ``RecurrentOptions`` (``--set meta.recurrent.FIELD=VALUE``) are the
options of every contextual (GRU, attention) algorithm: Meta-RNN-reward and Meta-Attention
read them too.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from metairl_jax.algorithms.base import make_adapt, meta_train
from metairl_jax.algorithms.policy_meta_airl import GlobalPolicy
from metairl_jax.algorithms.spec import AlgorithmSpec
from metairl_jax.checks import own_step, positive
from metairl_jax.policy import PolicyVars
from metairl_jax.reptile import meta_batch_mean, pool_stats, transfer_stats

if TYPE_CHECKING:  # annotations only: MetaConfig holds this module's RecurrentOptions
    from metairl_jax.algorithms.config import MetaConfig


@dataclasses.dataclass(frozen=True)
class RecurrentOptions:
    """The contextual policies' batches and normaliser."""

    # A batch is ``trials`` trials of ``episodes_per_trial`` episodes each, minibatched over
    # whole trials for back-propagation through time.
    episodes_per_trial: int = 2
    trials: int = 16
    minibatches: int = 1  # BPTT cost on the CPU is per minibatch: one scan per epoch
    # The meta-policy's observation normaliser pools every training task's data (uncapped),
    # instead of being ~the last task's after each meta-iteration; the test-time start reads
    # it (reptile.pool_stats).
    pooled_stats: bool = True

    def check(self, label: str = "meta.recurrent", minibatched: bool = True) -> None:
        """``minibatched``: a contextual algorithm runs (its trials are minibatched whole)."""
        for name in ("episodes_per_trial", "trials", "minibatches"):
            positive(f"{label}.{name}", getattr(self, name))
        if minibatched and self.trials % self.minibatches:
            raise ValueError(
                f"{label}.trials={self.trials} is not divisible by {label}.minibatches="
                f"{self.minibatches} (Meta-RNN minibatches whole trials)"
            )


@dataclasses.dataclass(frozen=True)
class MetaRNNOptions:
    """Meta-RNN's own choices (``--set meta.meta_rnn.FIELD=VALUE``)."""

    # Its Reptile step α for φ where validation tasks chose one apart from the other
    # algorithms' (the PointMass and MuJoCo paper presets: 0.5; docs/reports/fidelity.md,
    # "Meta-RNN's reward step and normaliser"); None takes meta.reward_step. θ moves with β = 1.
    reward_step: float | None = None

    def check(self, label: str = "meta.meta_rnn") -> None:
        own_step(f"{label}.reward_step", self.reward_step)


@dataclasses.dataclass(frozen=True)
class ContinuousPolicy(GlobalPolicy):
    """θ carried from task to task (Reptile with β = 1); with ``RecurrentOptions.pooled_stats``
    the normaliser pools each inner run's own data into the meta one instead of being
    replaced."""

    def update(self, meta_policy, local, ids, cfg: MetaConfig, prior: float):
        if not cfg.recurrent.pooled_stats:
            return super().update(meta_policy, local, ids, cfg, prior)
        params = meta_batch_mean(local.params)
        start = transfer_stats(meta_policy.obs_stats, prior)
        return PolicyVars(params, pool_stats(meta_policy.obs_stats, start, local.obs_stats))

    def step(self, cfg: MetaConfig) -> float:
        return 1.0


def configure(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    return dataclasses.replace(spec, reward_step=cfg.meta_rnn.reward_step)


SPEC = AlgorithmSpec(
    "meta_rnn",
    policy_kind="gru",
    policy=ContinuousPolicy(),
    configure=configure,
    label="Meta-RNN",
    rng_index=3,
    family="paper",
)

__all__ = [
    "SPEC",
    "ContinuousPolicy",
    "MetaRNNOptions",
    "RecurrentOptions",
    "configure",
    "make_adapt",
    "meta_train",
]
