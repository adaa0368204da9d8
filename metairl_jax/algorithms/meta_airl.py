"""Meta-AIRL (Gleave & Habryka 2018): Reptile on the reward only.

During meta-training the policy is either task-specific (one per training task, a stacked
pytree indexed by task id; the paper's choice) or random (fresh per task):
``MetaConfig.meta_airl_policy``. At test time the policy starts fresh and, as in their code,
trains against the frozen meta-reward for the first quarter of the budget, then both learn
(``MetaConfig.meta_airl_frozen_fraction``, default 0.25).
"""

import dataclasses

from metairl_jax.algorithms.base import (
    AlgorithmSpec,
    FreshPolicy,
    MetaConfig,
    TaskSpecificPolicy,
    make_adapt,
    meta_train,
)

META_AIRL_POLICIES = {"task_specific": TaskSpecificPolicy(), "random": FreshPolicy()}


def configure(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    return dataclasses.replace(
        spec,
        policy=META_AIRL_POLICIES[cfg.meta_airl_policy],
        frozen_reward_fraction=cfg.meta_airl_frozen_fraction,
    )


SPEC = AlgorithmSpec("meta_airl", policy=TaskSpecificPolicy(), configure=configure)

__all__ = ["SPEC", "configure", "make_adapt", "meta_train"]
