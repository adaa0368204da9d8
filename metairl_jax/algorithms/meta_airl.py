"""Meta-AIRL (Gleave & Habryka 2018): Reptile on the reward only.

    meta-iteration, task i drawn:
        θ_i ← the policy of task i (fresh the first time)         φ_i ← φ_G
        (θ_i, φ_i) ← M AIRL iterations on task i;  task i keeps θ_i
        φ_G ← φ_G + α (φ_i − φ_G)
    adaptation:
        θ ← fresh                                                  φ ← φ_G
        AIRL on θ alone for a fraction of the budget (φ frozen), then on both

Its options are ``MetaAIRLOptions`` (``--set meta.meta_airl.FIELD=VALUE``).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import jax

from metairl_jax.algorithms.base import make_adapt, meta_train
from metairl_jax.algorithms.spec import AlgorithmSpec, FreshPolicy, PolicyTransfer, tree_take
from metairl_jax.checks import choice, own_step

if TYPE_CHECKING:  # annotations only: MetaConfig holds this module's MetaAIRLOptions
    from metairl_jax.algorithms.config import MetaConfig


@dataclasses.dataclass(frozen=True)
class MetaAIRLOptions:
    """Meta-AIRL's choices."""

    # The meta-training policy: "task_specific" (one per training task, a stacked pytree
    # indexed by task id; the paper's choice) or "random" (fresh per task).
    policy: str = "task_specific"
    # The test-time policy-only phase (reward frozen at the meta-reward), as a fraction of the
    # adaptation iterations. population-irl's finetune freezes half (pol_itr = irl_itr =
    # it // 4: pirl/config/config.py:253-254); on validation tasks half scored decidedly
    # below a quarter, so a quarter (docs/reports/fidelity.md, item 16). 0 adapts both from
    # the start.
    frozen_fraction: float = 0.25
    # Its own Reptile step for φ where validation tasks chose one apart from the other
    # algorithms' (the paper preset's PointMassFriction: 0.5, docs/reports/fidelity.md, "The
    # Reptile step chosen on validation tasks"); None takes meta.reward_step. Its policies are
    # per task, so no policy step applies.
    reward_step: float | None = None

    def check(self, label: str = "meta.meta_airl") -> None:
        choice(f"{label}.policy", self.policy, tuple(META_AIRL_POLICIES))
        if not 0.0 <= self.frozen_fraction < 1.0:
            raise ValueError(f"{label}.frozen_fraction={self.frozen_fraction} must be in [0, 1)")
        own_step(f"{label}.reward_step", self.reward_step)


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
        policy=META_AIRL_POLICIES[cfg.meta_airl.policy],
        frozen_reward_fraction=cfg.meta_airl.frozen_fraction,
        reward_step=cfg.meta_airl.reward_step,
    )


SPEC = AlgorithmSpec(
    "meta_airl",
    policy=TaskSpecificPolicy(),
    configure=configure,
    label="Meta-AIRL",
    rng_index=1,
    family="paper",
)

__all__ = ["SPEC", "MetaAIRLOptions", "TaskSpecificPolicy", "configure", "make_adapt", "meta_train"]
