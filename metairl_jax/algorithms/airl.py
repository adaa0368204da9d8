"""Single-task AIRL baseline: nothing is meta-learned; AIRL from scratch on the test task."""

from metairl_jax.algorithms.base import AlgorithmSpec, make_adapt, meta_train

SPEC = AlgorithmSpec("airl", policy_transfer="none", transfer_reward=False, transfer_policy=False)

__all__ = ["SPEC", "make_adapt", "meta_train"]
