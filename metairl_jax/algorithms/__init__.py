"""The meta-IRL algorithms, by name."""

from metairl_jax.algorithms import (
    airl,
    meta_airl,
    meta_attention,
    meta_rnn,
    meta_rnn_reward,
    policy_meta_airl,
)
from metairl_jax.algorithms.base import (
    Adapter,
    AlgorithmSpec,
    ContextFit,
    FreshPolicy,
    GlobalPolicy,
    MetaConfig,
    MetaState,
    PolicyTransfer,
    TaskSpecificPolicy,
    adapt_iterations,
    adapt_results,
    airl_config_for,
    context_airl_steps,
    context_keys,
    init_meta_state,
    make_adapt,
    make_adapter,
    make_context_airl,
    make_meta_chunk,
    meta_train,
    transfer_stats_count,
    uses_airl_context,
)

ALGORITHMS: dict[str, AlgorithmSpec] = {
    m.SPEC.name: m.SPEC
    for m in (airl, meta_airl, policy_meta_airl, meta_rnn, meta_rnn_reward, meta_attention)
}


def get(name: str) -> AlgorithmSpec:
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[name]


__all__ = [
    "ALGORITHMS",
    "AlgorithmSpec",
    "ContextFit",
    "FreshPolicy",
    "GlobalPolicy",
    "MetaConfig",
    "PolicyTransfer",
    "TaskSpecificPolicy",
    "Adapter",
    "MetaState",
    "adapt_results",
    "make_adapter",
    "adapt_iterations",
    "airl_config_for",
    "context_airl_steps",
    "context_keys",
    "get",
    "init_meta_state",
    "make_adapt",
    "make_context_airl",
    "make_meta_chunk",
    "meta_train",
    "transfer_stats_count",
    "uses_airl_context",
]
