"""Single-task AIRL (Fu et al. 2018), the baseline: nothing is meta-learned.

    meta-iteration:   none
    adaptation:       θ ← fresh, φ ← fresh; AIRL on both for the interaction cap

Every meta-algorithm's test-time adaptation is this AIRL from a meta-learned start.
"""

from metairl_jax.algorithms.base import make_adapt, meta_train
from metairl_jax.algorithms.spec import AlgorithmSpec, FreshPolicy

SPEC = AlgorithmSpec(
    "airl",
    policy=FreshPolicy(),
    transfer_reward=False,
    label="AIRL (single task)",
    rng_index=0,
    family="paper",
)

__all__ = ["SPEC", "make_adapt", "meta_train"]
