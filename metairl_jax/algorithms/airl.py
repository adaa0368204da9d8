"""Single-task AIRL baseline: nothing is meta-learned; AIRL from scratch on the test task."""

from metairl_jax.algorithms.base import AlgorithmSpec, FreshPolicy, make_adapt, meta_train

SPEC = AlgorithmSpec("airl", policy=FreshPolicy(), transfer_reward=False)

__all__ = ["SPEC", "make_adapt", "meta_train"]
