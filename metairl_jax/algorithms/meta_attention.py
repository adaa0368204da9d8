"""Meta-Attention (the paper's future-work "Meta IRL with Attention"): Meta-RNN with its GRU
replaced by a SNAIL-style causal attention over the trial so far
(``metairl_jax.policy.AttentionPolicy``).

    meta-iteration, task i drawn:          as Meta-RNN's (θ continuously, φ by Reptile),
        the policy attending over the trial's past (s, a, d) (and r̂ with
        MetaConfig.attention_reward, as Meta-RNN-reward reads it)
    adaptation:                            as Meta-RNN's
"""

import dataclasses

from metairl_jax.algorithms.base import make_adapt, meta_train
from metairl_jax.algorithms.config import MetaConfig
from metairl_jax.algorithms.meta_rnn import ContinuousPolicy
from metairl_jax.algorithms.spec import AlgorithmSpec


def configure(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    return dataclasses.replace(spec, context_reward=cfg.attention_reward)


SPEC = AlgorithmSpec(
    "meta_attention",
    policy_kind="attention",
    policy=ContinuousPolicy(),
    configure=configure,
    label="Meta-Attention",
    rng_index=5,
    family="future_work",
)

__all__ = ["SPEC", "configure", "make_adapt", "meta_train"]
