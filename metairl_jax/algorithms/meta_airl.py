"""Meta-AIRL (Gleave & Habryka 2018): Reptile on the reward only.

    meta-iteration, task i drawn:
        θ_i ← the policy of task i (fresh the first time)         φ_i ← φ_G
        (θ_i, φ_i) ← M AIRL iterations on task i;  task i keeps θ_i
        φ_G ← φ_G + α (φ_i − φ_G)
    adaptation:
        θ ← fresh                                                  φ ← φ_G
        AIRL on θ alone for a fraction of the budget (φ frozen), then on both

During meta-training the policy is either task-specific (one per training task, a stacked
pytree indexed by task id; the paper's choice) or random (fresh per task):
``MetaConfig.meta_airl_policy``. The frozen phase is ``MetaConfig.meta_airl_frozen_fraction``
(its choice: docs/reports/fidelity.md, item 16).
"""

import dataclasses

import jax

from metairl_jax.algorithms.base import make_adapt, meta_train
from metairl_jax.algorithms.config import MetaConfig
from metairl_jax.algorithms.spec import AlgorithmSpec, FreshPolicy, PolicyTransfer, tree_take


@dataclasses.dataclass(frozen=True)
class TaskSpecificPolicy(PolicyTransfer):
    """One θ per training task (a stacked pytree indexed by task id), continued whenever its
    task is drawn; a fresh θ at test time (Meta-AIRL, the paper's choice)."""

    meta_trains = True

    def init(self, policy, key, n_tasks: int):
        return jax.vmap(policy.init)(jax.random.split(key, n_tasks))

    def starts(self, meta_policy, policy, ids, key, prior: float):
        return tree_take(meta_policy, ids)

    def update(self, meta_policy, local, ids, cfg: MetaConfig, prior: float):
        return jax.tree.map(lambda all_, new: all_.at[ids].set(new), meta_policy, local)


META_AIRL_POLICIES = {"task_specific": TaskSpecificPolicy(), "random": FreshPolicy()}


def configure(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    return dataclasses.replace(
        spec,
        policy=META_AIRL_POLICIES[cfg.meta_airl_policy],
        frozen_reward_fraction=cfg.meta_airl_frozen_fraction,
    )


SPEC = AlgorithmSpec(
    "meta_airl",
    policy=TaskSpecificPolicy(),
    configure=configure,
    label="Meta-AIRL",
    rng_index=1,
    family="paper",
)

__all__ = ["SPEC", "TaskSpecificPolicy", "configure", "make_adapt", "meta_train"]
