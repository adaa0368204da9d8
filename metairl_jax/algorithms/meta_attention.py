"""Meta-Attention (the paper's future-work "Meta IRL with Attention"): Meta-RNN with its GRU
replaced by a SNAIL-style causal attention over the trial so far
(``metairl_jax.policy.AttentionPolicy``), trained the same way: θ continuously by the AIRL
generator, φ by Reptile. ``MetaConfig.attention_reward`` adds r̂_{t−1} to its inputs, as
Meta-RNN-reward does for the GRU."""

import dataclasses

from metairl_jax.algorithms.base import (
    AlgorithmSpec,
    GlobalPolicy,
    MetaConfig,
    make_adapt,
    meta_train,
)


def configure(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    return dataclasses.replace(spec, context_reward=cfg.attention_reward)


SPEC = AlgorithmSpec(
    "meta_attention",
    policy_kind="attention",
    policy=GlobalPolicy(continuous=True),
    configure=configure,
)

__all__ = ["SPEC", "configure", "make_adapt", "meta_train"]
