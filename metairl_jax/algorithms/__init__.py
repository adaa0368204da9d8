"""The meta-IRL algorithms, by name: one registry."""

import dataclasses
import zlib

from metairl_jax.algorithms import (
    airl,
    meta_airl,
    meta_attention,
    meta_rnn,
    meta_rnn_reward,
    pemirl,
    policy_meta_airl,
)
from metairl_jax.algorithms.base import (
    Adapter,
    MetaState,
    adapt_results,
    init_meta_state,
    learned_reward,
    make_adapt,
    make_adapter,
    make_meta_chunk,
    meta_train,
    transfer_stats_count,
)
from metairl_jax.algorithms.budget import Budget, make_budget
from metairl_jax.algorithms.config import MetaConfig
from metairl_jax.algorithms.context import (
    ContextFit,
    ContextOptions,
    context_keys,
    make_context_airl,
)
from metairl_jax.algorithms.meta_airl import MetaAIRLOptions, TaskSpecificPolicy
from metairl_jax.algorithms.meta_attention import MetaAttentionOptions
from metairl_jax.algorithms.meta_rnn import ContinuousPolicy, MetaRNNOptions, RecurrentOptions
from metairl_jax.algorithms.meta_rnn_reward import MetaRNNRewardOptions
from metairl_jax.algorithms.policy_meta_airl import GlobalPolicy
from metairl_jax.algorithms.spec import (
    AlgorithmSpec,
    FreshPolicy,
    PolicyTransfer,
    Trainer,
    airl_config_for,
    uses_airl_context,
)

FAMILIES = ("paper", "future_work", "extension")

# Every algorithm by name, in registration order: the one list of them. The CLI's choices,
# the presets' ``--algo all`` / ``extended``, the reports' labels and each run's RNG index
# all come from here.
ALGORITHMS: dict[str, AlgorithmSpec] = {}


def register(spec: AlgorithmSpec) -> AlgorithmSpec:
    """Adds ``spec`` to the registry (a plug-in module's import calls it; the CLI's
    ``--import MODULE`` loads one) and returns it with its label and RNG index filled in.
    ``rng_index=-1`` derives the index from the name alone, so an extension's seeds depend
    on no other registration."""
    if not spec.name.isidentifier():
        raise ValueError(f"algorithm name {spec.name!r} must be an identifier")
    if spec.family not in FAMILIES:
        raise ValueError(f"{spec.name}: family {spec.family!r} not in {FAMILIES}")
    if spec.name in ALGORITHMS or spec.name in ("expert", "all", "extended"):
        raise ValueError(f"algorithm {spec.name!r} is already registered or reserved")
    if spec.options is not None:
        groups = {f.name for f in dataclasses.fields(MetaConfig)}
        if not (dataclasses.is_dataclass(spec.options) and not isinstance(spec.options, type)):
            raise ValueError(f"{spec.name}: options must be a dataclass instance (its defaults)")
        if spec.name in groups:
            raise ValueError(f"{spec.name}: meta.{spec.name} is a MetaConfig field already")
        nested = [f.name for f in dataclasses.fields(spec.options)
                  if dataclasses.is_dataclass(getattr(spec.options, f.name))]  # fmt: skip
        if nested:  # the config stores the group as plain (field, value) pairs
            raise ValueError(f"{spec.name}: options field(s) {nested} must be plain values")
    index = spec.rng_index
    if index < 0:
        index = 1000 + zlib.crc32(spec.name.encode()) % 1_000_000
    taken = {s.rng_index: s.name for s in ALGORITHMS.values()}
    if index in taken:
        raise ValueError(f"{spec.name}: RNG index {index} is {taken[index]}'s")
    if index != spec.rng_index or not spec.label:
        spec = dataclasses.replace(spec, label=spec.label or spec.name, rng_index=index)
    ALGORITHMS[spec.name] = spec
    return spec


def get(name: str) -> AlgorithmSpec:
    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[name]


def names(*families: str) -> tuple[str, ...]:
    """Registered names (of ``families``, or all), in registration order."""
    return tuple(n for n, s in ALGORITHMS.items() if not families or s.family in families)


def label(name: str) -> str:
    """The report label of ``name`` (the name itself when it is not registered: an old run
    folder may hold an algorithm this install lacks)."""
    return ALGORITHMS[name].label if name in ALGORITHMS else name


for _m in (airl, meta_airl, policy_meta_airl, meta_rnn, meta_rnn_reward, meta_attention, pemirl):
    register(_m.SPEC)


__all__ = [
    "ALGORITHMS",
    "FAMILIES",
    "AlgorithmSpec",
    "ContextFit",
    "ContextOptions",
    "ContinuousPolicy",
    "FreshPolicy",
    "GlobalPolicy",
    "MetaAIRLOptions",
    "MetaRNNOptions",
    "MetaRNNRewardOptions",
    "MetaAttentionOptions",
    "MetaConfig",
    "PolicyTransfer",
    "RecurrentOptions",
    "Trainer",
    "TaskSpecificPolicy",
    "Adapter",
    "Budget",
    "MetaState",
    "adapt_results",
    "make_adapter",
    "airl_config_for",
    "context_keys",
    "get",
    "label",
    "names",
    "register",
    "init_meta_state",
    "learned_reward",
    "make_adapt",
    "make_budget",
    "make_context_airl",
    "make_meta_chunk",
    "meta_train",
    "transfer_stats_count",
    "uses_airl_context",
]
