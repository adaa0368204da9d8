"""``AlgorithmSpec``: what one algorithm is (its policy network, how θ and φ cross tasks, the
label, RNG index and family the registry reads), and ``PolicyTransfer``, the policy's four
hooks. The shared meta-trainer and adapter (base.py) read only these properties."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp

from metairl_jax.airl import AIRLConfig
from metairl_jax.policy import RECURRENT_KINDS

if TYPE_CHECKING:  # annotations only: config.py imports the algorithm files
    from metairl_jax.algorithms.config import MetaConfig


def tree_take(tree, idx):
    return jax.tree.map(lambda x: x[idx], tree)


def broadcast(tree, n: int):
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (n, *x.shape)), tree)


class PolicyTransfer:
    """How an algorithm's policy θ crosses tasks (the hooks each algorithm's file picks):
    ``init`` its meta-learned form, ``starts`` the B inner runs' starting policies in a
    meta-iteration, ``update`` the meta-policy from the B adapted ones, ``test_start`` the
    test-time start. The base class is "no meta-learned policy": fresh everywhere."""

    meta_trains = False  # whether meta-training changes the policy at all

    def init(self, policy, key, n_tasks: int):
        return policy.init(key)

    def starts(self, meta_policy, policy, ids, key, prior: float):
        return jax.vmap(policy.init)(jax.random.split(key, ids.shape[0]))

    def update(self, meta_policy, local, ids, cfg: MetaConfig, prior: float):
        return meta_policy

    def test_start(self, meta_policy, policy, key, prior: float):
        return policy.init(key)


class Trainer:
    """An algorithm that is not Reptile over AIRL runs (PEMIRL) brings its own meta-training
    and adaptation; the shared functions of base.py hand these calls to it (``spec.trainer``).

    ``init_meta_state`` and ``make_meta_chunk`` have base.py's signatures and meanings;
    ``make_adapter(spec, cfg, env, budget)`` returns an ``Adapter``; ``meta_steps(spec, cfg,
    env, n_train_tasks)`` is one seed's meta-training env steps; ``learned_reward(spec, cfg,
    state)`` is ``(obs, action, next_obs, terminated) -> (f, g)`` of a test-time run's final
    ``state`` on the env's own transitions (what Table 1 reoptimises and EPIC compares)."""

    def init_meta_state(self, spec, cfg, env, key, n_tasks, *, tasks=None, demos=None):
        raise NotImplementedError

    def make_meta_chunk(self, spec, cfg, env, n_iterations: int):
        raise NotImplementedError

    def make_adapter(self, spec, cfg, env, budget):
        raise NotImplementedError

    def meta_steps(self, spec, cfg, env, n_train_tasks: int) -> int:
        raise NotImplementedError

    def learned_reward(self, spec, cfg, state):
        raise NotImplementedError


@dataclasses.dataclass(frozen=True)
class FreshPolicy(PolicyTransfer):
    """A fresh θ for every task, in meta-training and at test time (AIRL; Meta-AIRL's
    ``random`` variant)."""


@dataclasses.dataclass(frozen=True)
class AlgorithmSpec:
    """What one algorithm is: its policy network, how its policy and reward cross tasks, and
    (``configure``) the choices it takes from ``MetaConfig``."""

    name: str
    policy_kind: str = "mlp"
    policy: PolicyTransfer = FreshPolicy()
    transfer_reward: bool = True
    frozen_reward_fraction: float = 0.0  # test time: a policy-only phase first (Meta-AIRL)
    # its own Reptile step for φ (Meta-AIRL's option); None: MetaConfig.reward_step
    reward_step: float | None = None
    context_reward: bool = False  # its contextual policy reads r̂_{t−1} (MetaConfig.context)
    configure: Callable[[AlgorithmSpec, MetaConfig], AlgorithmSpec] | None = None
    trainer: Trainer | None = None  # its own meta-training and adaptation (not Reptile)
    # It reads a new task from the demos without gradient steps (PEMIRL's inferred m), so its
    # zero-shot evaluation is a reading of its own, reported beside the fine-tuned one.
    infers_task: bool = False
    # A plug-in's own option group: a frozen dataclass instance of its defaults (with an
    # optional ``check(label)``). ``--set meta.NAME.FIELD=V`` sets it; ``configure`` or the
    # trainer reads it with ``cfg.options(spec)``. The built-in groups are MetaConfig fields.
    options: Any = None
    # What the registry (metairl_jax/algorithms/__init__.py) and the reports read: the name
    # shown in tables and figures; the index every one of its RNG streams folds in (fixed
    # once results exist: reordering the registry must not move a seed; -1 lets ``register``
    # derive one from the name); "paper" (``--algo all``), "future_work" (the paper's two
    # ideas; ``--algo extended`` adds them) or "extension" (anything registered later).
    label: str = ""
    rng_index: int = -1
    family: str = "extension"

    @property
    def meta_trains(self) -> bool:
        return self.trainer is not None or self.transfer_reward or self.policy.meta_trains

    @property
    def zero_shot_reading(self) -> bool:
        """Whether its θ-fixed (before any gradient step) evaluation is a reading the reports
        show: the contextual policies (RL²-style) and the algorithms that infer the task."""
        return self.contextual or self.infers_task

    @property
    def contextual(self) -> bool:
        """A GRU or attention policy, evaluated on the last episode of a trial."""
        return self.policy_kind in RECURRENT_KINDS


def resolve_spec(spec: AlgorithmSpec, cfg: MetaConfig) -> AlgorithmSpec:
    """The spec with the algorithm's config-dependent choices made (``spec.configure``)."""
    return spec if spec.configure is None else spec.configure(spec, cfg)


def airl_config_for(spec: AlgorithmSpec, cfg: MetaConfig) -> AIRLConfig:
    """Contextual policies run trials (``cfg.recurrent``); the others episodes."""
    spec = resolve_spec(spec, cfg)
    a = dataclasses.replace(
        cfg.airl,
        policy_kind=spec.policy_kind,
        episodes_per_trial=1,
        context_reward=cfg.context.reward if spec.context_reward else "none",
    )
    if spec.policy_kind in RECURRENT_KINDS:
        rec = cfg.recurrent
        ppo = dataclasses.replace(a.ppo, n_envs=rec.trials, num_minibatches=rec.minibatches)
        a = dataclasses.replace(a, ppo=ppo, episodes_per_trial=rec.episodes_per_trial)
    return a


def uses_airl_context(spec: AlgorithmSpec, cfg: MetaConfig) -> bool:
    """Whether the algorithm's r̂ comes from a separate single-task AIRL run."""
    return resolve_spec(spec, cfg).context_reward and cfg.context.source == "airl"


__all__ = [
    "AlgorithmSpec",
    "FreshPolicy",
    "PolicyTransfer",
    "Trainer",
    "airl_config_for",
    "broadcast",
    "resolve_spec",
    "tree_take",
    "uses_airl_context",
]
