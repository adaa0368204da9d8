"""Meta-AIRL (Gleave & Habryka 2018): Reptile on the reward only.

During meta-training the policy is either task-specific (one per training task, a stacked
pytree indexed by task id; the paper's choice) or random (fresh per task):
``MetaConfig.meta_airl_policy``. At test time the policy starts fresh and, as in their code,
trains against the frozen meta-reward for the first quarter of the budget, then both learn
(``MetaConfig.meta_airl_frozen_fraction``, default 0.25).
"""

from metairl_jax.algorithms.base import AlgorithmSpec, make_adapt, meta_train

SPEC = AlgorithmSpec(
    "meta_airl",
    policy_transfer="task_specific",
    transfer_reward=True,
    transfer_policy=False,
    # frozen_reward_fraction comes from MetaConfig.meta_airl_frozen_fraction (resolve_spec)
)

__all__ = ["SPEC", "make_adapt", "meta_train"]
