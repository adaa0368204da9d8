"""Meta-RNN-reward (the paper's future-work "Utilizing Past Rewards"): Meta-RNN whose GRU also
reads r̂_{t−1}, a learned reward of the previous transition.

    meta-iteration, task i drawn:          as Meta-RNN's, the GRU's input (s_t, a_{t−1},
        d_{t−1}, r̂_{t−1}) with r̂ = f (or g: MetaConfig.context.reward) of
        the reward the AIRL iteration starts with (context.source="learned"), or of a
        separate AIRL run's on task i, frozen (context.source="airl": context.py)
    adaptation:                            as Meta-RNN's, r̂ from the adapted reward (or
        from a separate AIRL run on the k demos)

The GRU can then tell tasks apart by how their transitions are rewarded, not only by their
dynamics (on PointMass the dynamics say nothing about v_g).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from metairl_jax.algorithms.base import make_adapt, meta_train
from metairl_jax.algorithms.meta_rnn import ContinuousPolicy
from metairl_jax.algorithms.spec import AlgorithmSpec
from metairl_jax.checks import own_step

if TYPE_CHECKING:  # annotations only: MetaConfig holds this module's MetaRNNRewardOptions
    from metairl_jax.algorithms.config import MetaConfig


@dataclasses.dataclass(frozen=True)
class MetaRNNRewardOptions:
    """Meta-RNN-reward's own choices (``--set meta.meta_rnn_reward.FIELD=VALUE``)."""

    # Its Reptile step for φ where validation tasks chose one apart from the other algorithms'
    # (the paper preset's PointMassFriction: 0.5, docs/reports/fidelity.md, "Friction's
    # contextual reward step"); None takes meta.reward_step. θ moves with β = 1.
    reward_step: float | None = None

    def check(self, label: str = "meta.meta_rnn_reward") -> None:
        own_step(f"{label}.reward_step", self.reward_step)


def configure(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    return dataclasses.replace(spec, reward_step=cfg.meta_rnn_reward.reward_step)


SPEC = AlgorithmSpec(
    "meta_rnn_reward",
    policy_kind="gru",
    policy=ContinuousPolicy(),
    configure=configure,
    context_reward=True,
    label="Meta-RNN-reward",
    rng_index=4,
    family="future_work",
)

__all__ = ["SPEC", "MetaRNNRewardOptions", "configure", "make_adapt", "meta_train"]
