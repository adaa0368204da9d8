"""PolicyMetaAIRL (the paper's Algorithm 1): Reptile on both the policy θ_G and reward φ_G;
test-time AIRL starts from both."""

from metairl_jax.algorithms.base import AlgorithmSpec, GlobalPolicy, make_adapt, meta_train

SPEC = AlgorithmSpec("policy_meta_airl", policy=GlobalPolicy())

__all__ = ["SPEC", "make_adapt", "meta_train"]
